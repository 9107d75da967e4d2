"""Atomic file writes: a reader sees the old file or the whole new one, never half of one.

The one recipe every writer of CAMS uses: a temporary file in the target's own folder (so the
rename never crosses file systems), written, flushed and fsynced, given the mode a plain
``open()`` would give (``0o666`` less the umask; ``mkstemp`` alone would leave 0600), then
renamed over the target. On any failure -- a full disk, a read-only folder, Ctrl-C -- the
temporary file is removed, the old target is left as it was, and the error is one
:class:`~cams.errors.OutputFileError` sentence that names the target.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, Literal, overload

from cams.errors import OutputFileError

__all__ = ["atomic_write", "write_bytes_atomic", "write_json_atomic", "write_text_atomic"]


def _umask_mode() -> int:
    # os.umask can only be read by setting it; put it straight back.
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _why(err: OSError) -> str:
    return err.strerror or type(err).__name__


@overload
def atomic_write(
    path: str | os.PathLike[str], mode: Literal["wb"] = "wb"
) -> contextlib.AbstractContextManager[IO[bytes]]: ...
@overload
def atomic_write(
    path: str | os.PathLike[str], mode: Literal["w"]
) -> contextlib.AbstractContextManager[IO[str]]: ...
def atomic_write(path: str | os.PathLike[str], mode: str = "wb") -> Any:
    """Open ``path`` for writing, atomically; the file appears when the ``with`` block ends.

    Args:
        path: the target file; its folder is created if missing.
        mode: ``"wb"`` (bytes) or ``"w"`` (UTF-8 text).

    Raises:
        OutputFileError: the target is a folder, or the folder cannot be created or written,
            or the disk is full (the temporary file is removed; an old target stays intact).
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_write mode must be 'wb' or 'w', got {mode!r}")
    return _atomic_write(Path(path), mode)


@contextlib.contextmanager
def _atomic_write(target: Path, mode: str) -> Iterator[IO[Any]]:
    where = os.fspath(target)
    if target.is_dir():
        raise OutputFileError(f"cannot write {where!r}: it is a folder")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except (FileExistsError, NotADirectoryError):
        raise OutputFileError(
            f"cannot write {where!r}: a file stands where one of its folders should be"
        ) from None
    except OSError as err:
        raise OutputFileError(f"cannot write {where!r}: {_why(err)}") from None
    try:
        encoding = "utf-8" if mode == "w" else None
        with os.fdopen(handle, mode, encoding=encoding) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, target)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise OutputFileError(f"cannot write {where!r}: {_why(err)}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path, "wb") as f:
        f.write(data)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path, "w") as f:
        f.write(text)


def write_json_atomic(path: str | os.PathLike[str], document: Any) -> None:
    """Write ``document`` as indented JSON (plus a final newline) to ``path`` atomically.

    The document is serialised before the file is opened, so a value JSON cannot hold
    (NaN is written as JSON's non-standard ``NaN``; an object raises ``TypeError``) never leaves
    a temporary file behind.
    """
    text = json.dumps(document, indent=2) + "\n"
    write_text_atomic(path, text)
