"""Hostile sizes: thread counts, point counts and allocations are refused with one sentence.

Each case once took minutes, hung, raised an untyped error or aborted the interpreter.
"""

import inspect
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from cams import _geom
from cams.constants import MAX_THREADS_PER_CORE, ROTATION_TOLERANCE
from cams.errors import InvalidInputError
from cams.geometry import Mesh, max_num_threads, num_threads, set_num_threads
from cams.jobs import available_cores
from cli.main import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def default_threads_after(monkeypatch):
    yield
    monkeypatch.undo()  # the environment first: the default is read from it
    set_num_threads(0)


# -- threads ----------------------------------------------------------------------------
def test_the_thread_cap_is_a_few_per_usable_core():
    assert available_cores() == len(os.sched_getaffinity(0))
    assert max_num_threads() == MAX_THREADS_PER_CORE * available_cores()
    assert max_num_threads() >= 3  # the suite runs with 3 threads on a 2-core machine


@pytest.mark.parametrize("threads", [2**64, 2**64 - 1, 10**30, 4000, 100_000])
def test_huge_thread_counts_are_refused_at_once(threads):
    # 2**64 used to leak pyo3's OverflowError; 4000 took minutes, 100000 hung.
    with pytest.raises(InvalidInputError, match=r"threads must be a whole number from 0") as err:
        set_num_threads(threads)
    assert not isinstance(err.value, OverflowError)
    assert f"to {max_num_threads()}" in str(err.value) and str(threads) in str(err.value)


@pytest.mark.parametrize("threads", [-1, 1.5, "2", True, None, 2.0])
def test_non_counts_are_refused(threads):
    with pytest.raises(InvalidInputError, match="threads must be a whole number"):
        set_num_threads(threads)


def test_every_count_up_to_the_cap_is_taken(default_threads_after):
    for threads in (1, 3, np.int64(2), max_num_threads()):
        set_num_threads(threads)
        assert num_threads() == threads
    set_num_threads(0)
    assert num_threads() == available_cores()


@pytest.mark.parametrize(
    "value", ["abc", "-1", "1e3", "2.5", "4000", "99999999999999999999", "3 threads"]
)
def test_a_silly_thread_variable_is_refused_with_its_name(
    monkeypatch, default_threads_after, value
):
    monkeypatch.setenv("CAMS_NUM_THREADS", value)
    with pytest.raises(InvalidInputError, match=r"\$CAMS_NUM_THREADS must be a whole number"):
        set_num_threads(0)


@pytest.mark.parametrize(("value", "expected"), [(" 3 ", 3), ("1", 1), ("0", None), ("", None)])
def test_a_sensible_thread_variable_is_the_default(
    monkeypatch, default_threads_after, value, expected
):
    monkeypatch.setenv("CAMS_NUM_THREADS", value)
    set_num_threads(0)
    assert num_threads() == (expected or available_cores())


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **env},
    )


def test_the_thread_variable_is_read_before_the_first_batch_of_a_process():
    code = """
        from cams.errors import InvalidInputError
        from cams.geometry import Mesh
        try:
            Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
        except InvalidInputError as err:
            print(err)
    """
    result = _python(code, CAMS_NUM_THREADS="lots")
    assert result.returncode == 0, result.stderr
    assert "$CAMS_NUM_THREADS must be a whole number" in result.stdout
    assert "got 'lots'" in result.stdout
    result = _python(
        "from cams.geometry import num_threads\nprint(num_threads())", CAMS_NUM_THREADS="3"
    )
    assert result.stdout.split() == ["3"], result.stderr


# -- memory -----------------------------------------------------------------------------
def test_results_that_do_not_fit_raise_memory_error_instead_of_aborting():
    # 1e8 points: the input is 2.4 GB of zero pages never written (address space, not memory).
    # The cap leaves 512 MiB above that: room for numpy's finiteness scratch (0.3 GB), none for
    # the engine's results (0.8 GB for the distances alone). The engine used to abort
    # (exit 134, "memory allocation failed"); now each batch raises MemoryError and the
    # process goes on.
    code = """
        import resource
        import numpy as np
        from cams.geometry import Mesh

        mesh = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                    [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
        small = np.full((600, 3), 0.25)
        before = mesh.signed_distance(small).distance  # threads started before the cap
        points = np.zeros((100_000_000, 3))
        with open("/proc/self/status") as status:
            size_kb = next(int(line.split()[1]) for line in status if line.startswith("VmSize"))
        cap = size_kb * 1024 + 512 * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (cap, resource.getrlimit(resource.RLIMIT_AS)[1]))
        for query in (mesh.signed_distance, mesh.winding_number):
            try:
                query(points)
            except MemoryError as err:
                print("MemoryError:", err)
        assert (mesh.signed_distance(small).distance == before).all()
        print("still answering")
    """
    result = _python(code)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    lines = result.stdout.splitlines()
    assert len(lines) == 3, result.stdout
    for line in lines[:2]:
        assert line.startswith("MemoryError: not enough memory for the")
        assert "of 100000000 rows" in line and "query fewer rows at a time" in line
    assert lines[2] == "still answering"


# -- the command line -------------------------------------------------------------------
def _run_main(monkeypatch, capsys, args):
    monkeypatch.setattr("sys.argv", ["cams", *args])
    try:
        main()
    except SystemExit as stop:
        return stop.code, capsys.readouterr()
    return 0, capsys.readouterr()


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--points", "10000000000"], "--points"),
        (["--points", "10000001"], "--points"),
        (["--threads", "99999999999999999999"], "--threads"),
        (["--threads", "100000"], "--threads"),
        (["--threads", str(max_num_threads() + 1)], "threads"),
    ],
)
def test_inspect_refuses_huge_counts_with_exit_code_2(monkeypatch, capsys, args, named):
    code, captured = _run_main(monkeypatch, capsys, ["geometry", "inspect", *args])
    assert code == 2
    assert named in captured.err
    assert "Traceback" not in captured.err


def test_inspect_refuses_a_silly_thread_variable(monkeypatch, capsys, default_threads_after):
    monkeypatch.setenv("CAMS_NUM_THREADS", "all of them")
    code, captured = _run_main(monkeypatch, capsys, ["geometry", "inspect", "--points", "10"])
    assert code == 2
    assert "$CAMS_NUM_THREADS must be a whole number" in captured.err
    assert "Traceback" not in captured.err


# -- thresholds: one home ---------------------------------------------------------------
def test_the_engine_has_no_defaults_of_its_own():
    """Every threshold comes from cams.constants through the wrapper: the extension's
    methods take no default values that could drift from them."""
    methods = [getattr(_geom.Mesh, name) for name in dir(_geom.Mesh) if not name.startswith("_")]
    methods += [_geom.nnls_batch, _geom.set_num_threads]
    signatures = {m.__name__: m.__text_signature__ for m in methods if callable(m)}
    assert "hand_part_frames" in signatures and "signed_distance" in signatures
    for name, signature in signatures.items():
        assert signature is not None and "=" not in signature, (name, signature)


def test_the_wrapper_passes_the_named_thresholds():
    from cams.constants import CONTACT_DISTANCE, CONTACT_NORMAL_ANGLE, PENETRATION_DEPTH

    defaults = {
        name: p.default
        for method in (Mesh.hand_part_frames, Mesh.project_contact, Mesh.contact_patch)
        for name, p in inspect.signature(method).parameters.items()
        if p.default is not inspect.Parameter.empty
    }
    assert defaults["penetration_depth"] == PENETRATION_DEPTH
    assert defaults["contact_distance"] == CONTACT_DISTANCE
    assert defaults["max_angle"] == CONTACT_NORMAL_ANGLE


def _tilted_pose(angle: float) -> np.ndarray:
    """A pose whose rotation block is a rotation scaled by (1 + angle): off-orthonormal."""
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("z", 0.3).as_matrix() * (1 + angle)
    return pose


def test_the_rotation_tolerance_is_the_engines():
    # |R^T R - I| of R scaled by (1 + e) is about 2e: half the tolerance passes, twice fails.
    tm = trimesh.creation.box()
    mesh = Mesh(tm.vertices, tm.faces)
    hand = np.zeros((1, 4, 3))
    mesh.hand_part_frames(hand, _tilted_pose(0.25 * ROTATION_TOLERANCE)[None])
    with pytest.raises(InvalidInputError, match="not a rigid transform"):
        mesh.hand_part_frames(hand, _tilted_pose(ROTATION_TOLERANCE)[None])
