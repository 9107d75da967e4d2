"""The CLI starts at once: its modules and help pages import no heavy library.

Behaviour, not timing: a fresh interpreter imports the CLI (or prints each help page) and reports
which of the heavy modules it loaded. torch alone costs seconds; the Rust engine, scipy and
trimesh are needed only by the commands that run them.
"""

import json
import subprocess
import sys
from pathlib import Path

import typer.main

from cli.main import app

ROOT = Path(__file__).resolve().parent.parent

#: Modules no help page and no import of the CLI may load (the simulator's among them).
HEAVY = ("torch", "cams._geom", "scipy", "trimesh", "mujoco", "coacd")


def _command_paths(command: object, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every command and group under ``command``, as the words that name it."""
    paths = [path]
    for name, sub in sorted(getattr(command, "commands", {}).items()):
        paths += _command_paths(sub, (*path, name))
    return paths


HELP_PAGES = _command_paths(typer.main.get_command(app))


def _run_python(code: str) -> dict:
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.splitlines()[-1])


def test_every_command_is_found():
    assert ("object", "render") in HELP_PAGES and ("score",) in HELP_PAGES
    assert ("geometry", "inspect") in HELP_PAGES and ("hand", "inspect") in HELP_PAGES


def test_no_help_page_loads_a_heavy_module():
    # One interpreter prints every page; the heavy modules new after each page are charged to it.
    code = (
        "import contextlib, io, json, sys\n"
        "from cli.main import main\n"
        f"seen = {{m for m in {HEAVY!r} if m in sys.modules}}\n"
        "report = {'(import)': sorted(seen)}\n"
        f"for words in {HELP_PAGES!r}:\n"
        "    sys.argv = ['cams', *words, '--help']\n"
        "    page = io.StringIO()\n"
        "    with contextlib.redirect_stdout(page):\n"
        "        try:\n"
        "            main()\n"
        "        except SystemExit as stop:\n"
        "            assert stop.code in (0, None), (words, stop.code)\n"
        "    assert 'Usage' in page.getvalue(), (words, page.getvalue())\n"
        f"    new = [m for m in {HEAVY!r} if m in sys.modules and m not in seen]\n"
        "    seen.update(new)\n"
        "    report[' '.join(words) or '(root)'] = new\n"
        "print(json.dumps(report))\n"
    )
    report = _run_python(code)
    assert set(report) == {"(import)"} | {" ".join(p) or "(root)" for p in HELP_PAGES}
    assert {page: new for page, new in report.items() if new} == {}


def test_input_checks_take_tensors_without_importing_torch():
    # cams.checks recognises a tensor only when torch is loaded: it never loads torch itself.
    loaded = _run_python(
        "import json, sys\n"
        "from cams.checks import as_float_array, as_index_array\n"
        "as_float_array([[0.0, 1.0, 2.0]], ('N', 3), 'points')\n"
        "as_index_array([[0, 1, 2]], ('F', 3), 'faces')\n"
        "print(json.dumps(['torch' in sys.modules]))\n"
    )
    assert loaded == [False]


def test_input_checks_still_read_torch_tensors():
    import torch

    from cams.checks import as_float_array, as_index_array

    points = as_float_array(torch.ones(4, 3, dtype=torch.float32), ("N", 3), "points")
    faces = as_index_array(torch.tensor([[0, 1, 2]]), ("F", 3), "faces")
    assert points.dtype.name == "float64" and points.shape == (4, 3)
    assert faces.tolist() == [[0, 1, 2]]
