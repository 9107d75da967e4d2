"""The ``cams`` command line: argument parsing, progress and tables; no algorithms."""
