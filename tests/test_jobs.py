"""The worker pool (cams.jobs) with real processes: outcomes in order, every failure kept per
input, workers capped, one thread each, and a quiet Ctrl-C."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from cams.errors import InvalidInputError, MotionFileError
from cams.jobs import JobError, available_cores, plan_workers, run_jobs


def _job(item: str):
    """A job for the tests (module level, so spawned workers can import it)."""
    if item == "value-error":
        raise ValueError("not a number")
    if item == "out-of-memory":
        np.ones(2**62, dtype=np.uint8)  # numpy's MemoryError, raised before any allocation
    if item == "cams":
        raise MotionFileError(f"{item}.npz is not a motion")
    if item == "key":
        raise KeyError("lid")
    if item == "exit":
        raise SystemExit(4)
    if item == "interrupt":
        raise KeyboardInterrupt
    if item == "die":
        os._exit(1)  # the worker process vanishes, as one killed for memory does
    threads = None
    if "cams.geometry" in sys.modules:
        from cams.geometry import num_threads

        threads = num_threads()
    return item, os.getpid(), threads


def _check_failures(outcomes):
    kinds = {o.item: o.kind for o in outcomes if isinstance(o, JobError)}
    assert kinds.keys() == {"value-error", "out-of-memory", "cams", "key"}
    assert kinds["value-error"] == "ValueError" and kinds["key"] == "KeyError"
    assert kinds["out-of-memory"].endswith("MemoryError")  # numpy's own subclass
    assert kinds["cams"] == "MotionFileError"
    for outcome in outcomes:
        if isinstance(outcome, JobError):
            assert outcome.message.startswith(outcome.item) or outcome.item in outcome.message
    messages = {o.item: o.message for o in outcomes if isinstance(o, JobError)}
    assert messages["value-error"] == "value-error: ValueError: not a number"
    assert messages["out-of-memory"].startswith(
        "out-of-memory: not enough memory (Unable to allocate"
    )
    assert messages["cams"] == "cams.npz is not a motion"  # names its input already


ITEMS = ["a", "value-error", "b", "out-of-memory", "cams", "c", "key", "d"]


def test_inline_every_exception_becomes_the_inputs_error_and_the_rest_run():
    progress = []
    results = run_jobs(_job, ITEMS, workers=1, progress=progress.append)
    assert results.workers == 1 and progress == ITEMS
    _check_failures(results.outcomes)
    assert [v[0] for v in results.values] == ["a", "b", "c", "d"]
    assert {v[1] for v in results.values} == {os.getpid()}


@pytest.mark.parametrize("stop", ["interrupt", "exit"])
def test_only_ctrl_c_and_exit_stop_the_batch(stop):
    with pytest.raises((KeyboardInterrupt, SystemExit)):
        run_jobs(_job, ["a", stop, "b"], workers=1)


def test_worker_processes_keep_order_collect_every_failure_and_are_capped():
    progress = []
    results = run_jobs(_job, ITEMS, workers=10_000, progress=progress.append)
    assert results.requested == 10_000 and results.capped
    assert results.workers == min(available_cores(), len(ITEMS))
    assert sorted(progress) == sorted(ITEMS)
    _check_failures(results.outcomes)
    values = results.values
    assert [v[0] for v in values] == ["a", "b", "c", "d"]  # input order, not finishing order
    pids = {v[1] for v in values}
    assert len(pids) <= results.workers
    if results.workers > 1:
        assert os.getpid() not in pids
        assert {v[2] for v in values} == {1}  # one engine thread per worker


def test_a_worker_that_dies_fails_its_inputs_and_nothing_hangs():
    if available_cores() < 2:
        pytest.skip("one core: the jobs run inline, where os._exit would end the test")
    results = run_jobs(_job, ["die", "a"], workers=2)
    died = [o for o in results.outcomes if isinstance(o, JobError)]
    assert died and died[0].item == "die" and "worker process running it died" in died[0].message


def test_the_cap():
    cores = available_cores()
    assert plan_workers(None, 5) == plan_workers(0, 5) == min(cores, 5)
    assert plan_workers(10_000, 3) == min(cores, 3)
    assert plan_workers(4, 0) == 1
    with pytest.raises(InvalidInputError, match="workers"):
        plan_workers(-1, 3)
    with pytest.raises(InvalidInputError, match="workers"):
        plan_workers(2.5, 3)  # type: ignore[arg-type]


_INTERRUPTED_SCRIPT = """
import sys, time
from pathlib import Path
if __name__ == "__mp_main__":
    time.sleep(2.0)  # a worker still starting (importing its modules) when Ctrl-C comes

def job(seconds):
    Path(sys.argv[1], str(seconds)).touch()  # says the job runs
    time.sleep(seconds)

if __name__ == "__main__":
    from cams.jobs import run_jobs
    print("starting", flush=True)
    try:
        run_jobs(job, [60.0, 61.0, 62.0], workers=2)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(130)
    print("finished", flush=True)
"""


def _children(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux's /proc")
@pytest.mark.parametrize("when", ["starting", "running"])
def test_ctrl_c_stops_the_batch_once_and_quietly(tmp_path, when):
    if available_cores() < 2:
        pytest.skip("one core: no worker processes to interrupt")
    script = tmp_path / "batch.py"
    script.write_text(textwrap.dedent(_INTERRUPTED_SCRIPT))
    started = tmp_path / "started"
    started.mkdir()
    process = subprocess.Popen(
        [sys.executable, os.fspath(script), os.fspath(started)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a shell gives a command
        cwd=Path(__file__).resolve().parents[1],
    )
    try:
        assert process.stdout is not None and process.stdout.readline() == "starting\n"
        deadline = time.monotonic() + 120
        # Two workers (and the resource tracker) exist: spawned, still importing...
        while len(_children(process.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        if when == "running":  # ...or past their start, each running a job
            while len(list(started.iterdir())) < 2 and time.monotonic() < deadline:
                time.sleep(0.05)
        else:
            time.sleep(0.5)
        os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        out, err = process.communicate(timeout=60)  # far less than the jobs' 60 s
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert process.returncode == 130, err
    assert out == "interrupted\n"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err


def _torch_job(size: int):
    import torch

    return torch.empty(size, dtype=torch.uint8).numel()


def test_a_torch_allocation_failure_reads_as_not_enough_memory():
    # torch's CPU allocator raises a RuntimeError "[enforce fail at alloc_cpu.cpp ...]".
    results = run_jobs(_torch_job, [2**50, 8], workers=1, label=str)
    failed, fine = results.outcomes
    assert isinstance(failed, JobError) and failed.kind == "RuntimeError"
    assert failed.message == f"{2**50}: not enough memory (torch could not allocate a tensor)"
    assert fine == 8
