"""The one atomic-write helper: whole files or none, the umask's mode, one sentence on failure."""

import os
import stat
import subprocess
import sys
import textwrap

import pytest

from cams.errors import CamsError, OutputFileError
from cams.io import atomic_write, write_bytes_atomic, write_json_atomic, write_text_atomic


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_writes_whole_files_with_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        write_bytes_atomic(tmp_path / "a.bin", b"\x00\x01")
        write_text_atomic(tmp_path / "sub" / "b.txt", "héllo")
        write_json_atomic(tmp_path / "c.json", {"x": [1, 2]})
    finally:
        os.umask(old)
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "sub" / "b.txt").read_text(encoding="utf-8") == "héllo"
    assert (tmp_path / "c.json").read_text() == '{\n  "x": [\n    1,\n    2\n  ]\n}\n'
    for name in ("a.bin", "c.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640  # 0o666 & ~0o027
    assert _leftovers(tmp_path) == []


def test_a_failure_inside_the_block_keeps_the_old_file_and_no_temp(tmp_path):
    target = tmp_path / "keep.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as f:
        f.write("half of the new")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert _leftovers(tmp_path) == []


def test_json_that_cannot_be_serialised_leaves_nothing(tmp_path):
    with pytest.raises(TypeError):
        write_json_atomic(tmp_path / "x.json", {"a": object()})
    assert list(tmp_path.iterdir()) == []


def test_a_folder_in_the_way_is_one_sentence(tmp_path):
    (tmp_path / "out.json").mkdir()
    with pytest.raises(OutputFileError, match="it is a folder"):
        write_json_atomic(tmp_path / "out.json", {})
    assert _leftovers(tmp_path) == []


def test_an_unwritable_place_is_one_sentence(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputFileError, match="cannot write") as info:
        write_text_atomic(tmp_path / "file" / "below.txt", "x")  # a file where a folder should be
    assert "a file stands where one of its folders should be" in str(info.value)
    with pytest.raises(OutputFileError, match="a file stands where"):
        write_text_atomic(tmp_path / "file" / "deeper" / "below.txt", "x")
    assert isinstance(info.value, CamsError) and isinstance(info.value, OSError)
    with pytest.raises(OutputFileError, match="cannot write"):
        write_text_atomic("/proc/cams-cannot-write-here.txt", "x")


def test_a_full_disk_leaves_the_old_file_and_no_temp(tmp_path):
    # RLIMIT_FSIZE makes writes past 1 kB fail with EFBIG, as a full disk fails with ENOSPC.
    target = tmp_path / "big.bin"
    target.write_bytes(b"old")
    script = textwrap.dedent(
        f"""
        import resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1024, 1024))
        from cams.errors import OutputFileError
        from cams.io import write_bytes_atomic
        try:
            write_bytes_atomic({os.fspath(target)!r}, b"x" * 100_000)
        except OutputFileError as err:
            print(err)
            sys.exit(3)
        """
    )
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert run.returncode == 3, run.stderr
    assert "cannot write" in run.stdout and "big.bin" in run.stdout
    assert target.read_bytes() == b"old"
    assert _leftovers(tmp_path) == []


def test_only_write_modes_are_accepted(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        atomic_write(tmp_path / "x", "a")  # type: ignore[call-overload]
