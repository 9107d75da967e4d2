"""Dataset storage: the plan, the manifest, refusals, a killed run resumed, the command line."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cams.dataset.storage import (
    MANIFEST,
    PROGRESS,
    DatasetParameters,
    make_dataset,
    plan_dataset,
    read_manifest,
    summarize_manifest,
)
from cams.errors import InvalidInputError, OutputFileError
from cams.metrics import score_file
from cli.main import app

ROOT = Path(__file__).resolve().parents[1]
#: A tiny dataset: two laptop instances (one per split), two sequences each, few fit steps.
TINY = DatasetParameters(
    categories=("laptop",), train_instances=1, test_instances=1, sequences=2, effort=0.05
)


def _files(folder: Path) -> dict[str, bytes]:
    return {
        os.fspath(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny dataset, made in one uninterrupted run."""
    out = tmp_path_factory.mktemp("reference") / "data"
    report = make_dataset(out, TINY, workers=1)
    assert report.complete and report.made == 4 and not report.errors
    return out


def test_the_plan_splits_by_instance_and_balances_the_modes():
    params = DatasetParameters(("laptop", "bucket"), 6, 3, 4, seed=5)
    specs = plan_dataset(params)
    assert specs == plan_dataset(params)  # a pure function of the parameters
    assert len(specs) == 2 * 9 * 4
    for category, modes in (("laptop", 3), ("bucket", 2)):
        mine = [s for s in specs if s.category == category]
        train = {s.instance for s in mine if s.split == "train"}
        test = {s.instance for s in mine if s.split == "test"}
        assert len(train) == 6 and len(test) == 3 and not train & test
        for split in ("train", "test"):
            counts = {}
            for s in mine:
                if s.split == split:
                    counts[s.mode] = counts.get(s.mode, 0) + 1
            assert len(counts) == modes
            assert max(counts.values()) - min(counts.values()) <= 1 + (split == "test")
    assert len({s.name for s in specs}) == len(specs)
    other = plan_dataset(DatasetParameters(("laptop", "bucket"), 6, 3, 4, seed=6))
    assert {s.instance for s in other} != {s.instance for s in specs}


def test_the_plan_passes_over_pliers_that_cannot_lie_open_on_the_table():
    # Wide open, some pliers tip (the upper half's handle hangs out beyond the lower half);
    # every planned instance stands in the start state, checked here with all of its table
    # vertices as supports.
    from cams.metrics import ScoreParams, score_sequence
    from cams.objects.examples import example_goal_document
    from cams.objects.generators import generate
    from cams.objects.goals import parse_goals
    from cams.objects.trajectory import object_trajectory

    def stands(seed):
        obj = generate("pliers", seed)
        start = object_trajectory(obj, parse_goals(example_goal_document("pliers"), obj))
        poses = start.part_poses[:1].repeat(5, axis=0)
        far = [[[10.0, 10.0, 10.0]]] * 5
        return score_sequence(obj, far, poses, params=ScoreParams(table_samples=10**5)).mov

    planned = {s.instance for s in plan_dataset(DatasetParameters(("pliers",), 8, 2, 2))}
    assert all(stands(seed) == 1.0 for seed in planned)
    assert any(stands(seed) == 0.0 for seed in range(8))  # such pliers exist


def test_bad_parameters_are_one_sentence():
    with pytest.raises(InvalidInputError, match="unknown category 'chair'"):
        DatasetParameters(("chair",), 1, 1, 1)
    with pytest.raises(InvalidInputError, match="at least one instance"):
        DatasetParameters(("laptop",), 0, 0, 1)
    with pytest.raises(InvalidInputError, match="hand must be"):
        DatasetParameters(("laptop",), 1, 0, 1, hand="robot")


def test_the_manifest_lists_every_sequence_with_its_scores(reference):
    manifest = read_manifest(reference)
    assert manifest["status"] == "complete"
    assert manifest["generator"]["parameters"]["train_instances"] == 1
    records = manifest["sequences"]
    assert [r["file"] for r in records] == [f"{s.name}.npz" for s in plan_dataset(TINY)]
    assert {r["split"] for r in records} == {"train", "test"}
    train = {r["instance"] for r in records if r["split"] == "train"}
    assert train.isdisjoint({r["instance"] for r in records if r["split"] == "test"})
    for record in records[:2]:
        scored = score_file(reference / record["file"])
        assert record["scores"]["pen_percent"] == scored.pen_percent
        assert record["scores"]["mov"] == scored.mov
        assert record["frames"] == sum(record["stage_frames"]) + 1
    assert not (reference / PROGRESS).exists()
    summary = summarize_manifest(manifest)
    assert sum(g["sequences"] for g in summary["groups"]) == 4
    assert summary["overall"]["sequences"] == 4


def test_a_folder_holding_something_else_is_refused(reference, tmp_path):
    other = DatasetParameters(("laptop",), 1, 1, 2, seed=1, effort=0.05)
    with pytest.raises(OutputFileError, match=r"holds another dataset .*seed differs"):
        make_dataset(reference, other)
    with pytest.raises(OutputFileError, match=r"already holds this dataset.*--resume"):
        make_dataset(reference, TINY)
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(OutputFileError, match="not empty and holds no dataset manifest"):
        make_dataset(tmp_path, TINY)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_resuming_a_complete_dataset_changes_nothing(reference):
    before = _files(reference)
    report = make_dataset(reference, TINY, resume=True)
    assert report.complete and report.made == 0 and report.skipped == 4
    assert _files(reference) == before


def test_a_killed_run_resumes_to_the_same_bytes(reference, tmp_path):
    out = tmp_path / "data"
    script = textwrap.dedent(
        f"""
        from cams.dataset.storage import DatasetParameters, make_dataset
        params = DatasetParameters(("laptop",), 1, 1, 2, effort=0.05)
        make_dataset({os.fspath(out)!r}, params, workers=1)
        """
    )
    run = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT)
    try:
        deadline = time.monotonic() + 120
        while not list((out / PROGRESS).glob("*.json")):  # the first sequence is done
            assert run.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
        run.send_signal(signal.SIGKILL)
    finally:
        run.wait()
    assert run.returncode == -signal.SIGKILL
    assert read_manifest(out)["status"] == "incomplete"
    with pytest.raises(OutputFileError, match="was interrupted: add --resume"):
        make_dataset(out, TINY)
    report = make_dataset(out, TINY, resume=True)
    assert report.complete and report.skipped >= 1 and report.made == 4 - report.skipped
    assert _files(out) == _files(reference)


def _cams(*args, **kwargs):
    return CliRunner().invoke(app, [str(a) for a in args], **kwargs)


def test_show_prints_the_counts_and_scores(reference):
    result = _cams("dataset", "show", reference)
    assert result.exit_code == 0, result.output
    assert "thumb_under_edge" in result.output and "Overall" in result.output
    assert "train" in result.output and "test" in result.output


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--category", "chair"], "unknown category 'chair'"),
        (["--hand", "robot"], "--hand must be 'builtin' or 'mano'"),
    ],
)
def test_make_refuses_bad_options_with_one_sentence(tmp_path, args, words):
    result = _cams("dataset", "make", "--out", tmp_path / "d", "--sequences", 1, *args)
    assert result.exit_code == 2
    assert words in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "d").exists()


def test_make_refuses_a_bad_mode_file(tmp_path):
    folder = tmp_path / "modes"
    folder.mkdir()
    source = ROOT / "cams" / "data" / "grasp_modes" / "laptop.json"
    document = json.loads(source.read_text())
    document["modes"][0]["contacts"][0]["finger"] = "pinky"
    (folder / "laptop.json").write_text(json.dumps(document))
    result = _cams(
        "dataset", "make", "--category", "laptop", "--out", tmp_path / "d", "--modes", folder
    )
    assert result.exit_code == 2
    assert "finger 'pinky' does not exist" in result.output
    assert not (tmp_path / "d").exists()


def test_make_refuses_a_folder_of_another_dataset(reference):
    result = _cams(
        "dataset", "make", "--category", "laptop", "--train-instances", 1,
        "--test-instances", 1, "--sequences", 2, "--effort", 0.05, "--seed", 3,
        "--out", reference,
    )  # fmt: skip
    assert result.exit_code == 2
    assert "holds another dataset" in result.output


def test_filmstrips_render_one_png_per_mode(reference, tmp_path):
    result = _cams("dataset", "filmstrips", reference, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    modes = {(r["category"], r["mode"]) for r in read_manifest(reference)["sequences"]}
    written = sorted(p.name for p in tmp_path.glob("*.png"))
    assert written == sorted(f"{c}-{m}.png" for c, m in modes)
    assert all((tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for name in written)


def test_show_of_a_folder_without_a_dataset_is_one_sentence(tmp_path):
    result = _cams("dataset", "show", tmp_path)
    assert result.exit_code == 2
    assert "no dataset manifest" in result.output


def test_a_full_disk_is_one_sentence_and_leaves_no_temporary(tmp_path):
    # RLIMIT_FSIZE makes writes past 4 kB fail (EFBIG) as a full disk would (ENOSPC): the
    # manifest fits, the first motion file does not.
    out = tmp_path / "data"
    script = textwrap.dedent(
        f"""
        import resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
        from cli.main import main
        sys.argv = ["cams", "dataset", "make", "--category", "laptop", "--train-instances", "1",
                    "--test-instances", "0", "--sequences", "1", "--effort", "0.05",
                    "--workers", "1", "--out", {os.fspath(out)!r}]
        main()
        """
    )
    run = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 2, run.stderr
    assert "cannot write" in run.stderr and "Traceback" not in run.stderr
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST]
    assert read_manifest(out)["status"] == "incomplete"
