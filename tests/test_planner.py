"""The CVAE planner: shapes for any number of stages and parts, the loss against a numpy
rewrite, training that learns, checkpoints and their cards, a SIGKILLed run resumed, and two
gloo processes under torchrun against one process."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from cams.errors import InvalidInputError, ModelFileError
from cams.planner import (
    CamsCvae,
    LossWeights,
    PlannerConfig,
    TrainSettings,
    load_planner,
    load_training_data,
    planner_widths,
    pretrained_dir,
    train_planner,
)
from cams.planner.data import Batch
from cams.planner.evaluate import ModeClassifier, valid_samples
from cams.planner.losses import planner_loss
from cams.planner.model import temporal_encoding
from cli.main import app

ROOT = Path(__file__).resolve().parent.parent
#: Small widths: the tests train for seconds.
TINY = {
    "point_dim": 8,
    "condition_dim": 8,
    "latent_dim": 8,
    "token_width": 16,
    "encoder_width": 32,
    "target_width": 32,
    "sequence_width": 32,
}


def _settings(**kw):
    base = {
        "epochs": 3,
        "batch_size": 4,
        "learning_rate": 1e-3,
        "points_per_step": 64,
        "widths": TINY,
    }
    return TrainSettings(**{**base, **kw})


def _random_batch(stages, parts, b=3, k=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    r = lambda *s: torch.rand(*s, generator=g)  # noqa: E731
    targets = r(b, stages + 1, parts, 5, 7)
    targets[..., 0] = (targets[..., 0] > 0.5).float()
    return Batch(
        points=r(b, parts, 50, 6), goals=r(b, stages + 1, parts, 9), start_hand=r(b, 54),
        targets=targets, times=r(b, stages, k), start=r(b, stages, parts, k, 5, 15),
        end=r(b, stages, parts, k, 5, 15), contact=(r(b, stages, parts, k, 5) > 0.5).float(),
        near=(r(b, stages, parts, k, 5) > 0.3).float(),
    )  # fmt: skip


def _run(model, batch, noise=None, times=None):
    noise = torch.zeros(len(batch), model.config.latent_dim) if noise is None else noise
    return model(
        batch.points, batch.goals, batch.start_hand, batch.targets, batch.times, batch.start,
        batch.end, batch.contact, batch.near, noise, batch.times if times is None else times,
    )  # fmt: skip


@pytest.mark.parametrize(("stages", "parts"), [(2, 2), (3, 2), (2, 1)])
def test_the_model_takes_any_number_of_stages_and_parts_and_times(stages, parts):
    torch.manual_seed(0)
    model = CamsCvae(PlannerConfig(stages, parts, **TINY))
    out, mu, _ = _run(model, _random_batch(stages, parts), times=torch.linspace(0, 1, 7))
    assert out.target_logits.shape == (3, stages + 1, parts, 5)
    assert out.target_positions.shape == (3, stages + 1, parts, 5, 3)
    assert out.start.shape == out.end.shape == (3, stages, parts, 7, 5, 15)
    assert out.contact_logits.shape == (3, stages, parts, 7, 5)
    assert mu.shape == (3, TINY["latent_dim"])


def test_a_sample_decodes_the_same_alone_as_in_a_batch():
    torch.manual_seed(1)
    model = CamsCvae(PlannerConfig(2, 2, **TINY)).eval()
    batch = _random_batch(2, 2, b=4)
    whole = _run(model, batch)[0]
    one = Batch(**{k: getattr(batch, k)[2:3] for k in batch.__dataclass_fields__})
    alone = _run(model, one)[0]
    torch.testing.assert_close(alone.start, whole.start[2:3], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(alone.target_logits, whole.target_logits[2:3], rtol=1e-5, atol=1e-6)


def test_the_temporal_encoding_is_the_issue_s_frequencies():
    t = torch.tensor([0.0, 0.25, 0.7])
    got = temporal_encoding(t, 6).numpy()
    k = np.arange(6)
    expected = np.concatenate(
        [np.sin(2.0**k * np.pi * t.numpy()[:, None]), np.cos(2.0**k * np.pi * t.numpy()[:, None])],
        1,
    )
    np.testing.assert_allclose(got, expected, atol=1e-6)


def _numpy_loss(out, batch, mu, log_var, w):
    """The loss rewritten with plain numpy loops over samples (the module docstring's rules)."""
    sig = lambda x: 1 / (1 + np.exp(-x))  # noqa: E731
    bce = lambda p, y: -(y * np.log(sig(p)) + (1 - y) * np.log(1 - sig(p)))  # noqa: E731
    n = lambda x: x.detach().numpy().astype(np.float64)  # noqa: E731
    totals = []
    for i in range(len(batch)):
        flag = n(batch.targets)[i, ..., 0]
        flags = (
            bce(n(out.target_logits)[i], flag).mean()
            + bce(n(out.contact_logits)[i], n(batch.contact)[i]).mean()
            + bce(n(out.near_logits)[i], n(batch.near)[i]).mean()
        )
        count = max(flag.sum(), 1.0)
        pos = (
            ((n(out.target_positions)[i] - n(batch.targets)[i, ..., 1:4]) ** 2).sum(-1) * flag
        ).sum() / count
        nor = (
            ((n(out.target_normals)[i] - n(batch.targets)[i, ..., 4:7]) ** 2).sum(-1) * flag
        ).sum() / count
        tip = dirs = 0.0
        for got, true, tflag in (
            (out.start, batch.start, flag[:-1]),
            (out.end, batch.end, flag[1:]),
        ):
            mask = tflag[:, :, None, :] * n(batch.near)[i]
            err = (n(got)[i] - n(true)[i]) ** 2 * mask[..., None]
            tip += err[..., 12:].mean()
            dirs += err[..., :12].mean()
        m, lv = n(mu)[i], n(log_var)[i]
        kl = -0.5 * np.mean(1 + lv - m**2 - np.exp(lv))
        totals.append(
            w.flags * flags
            + w.position * pos
            + w.normal * nor
            + w.tip * tip
            + w.directions * dirs
            + w.kl * kl
        )
    return np.array(totals)


def test_the_loss_matches_a_numpy_rewrite():
    torch.manual_seed(2)
    model = CamsCvae(PlannerConfig(2, 2, **TINY))
    batch = _random_batch(2, 2, b=3)
    out, mu, log_var = _run(model, batch, noise=torch.randn(3, TINY["latent_dim"]))
    weights = LossWeights()
    total, _ = planner_loss(out, batch, mu, log_var, weights)
    np.testing.assert_allclose(
        total.detach().numpy(), _numpy_loss(out, batch, mu, log_var, weights), rtol=1e-4
    )


def test_training_learns_and_the_checkpoint_reloads(training_file, tmp_path):
    data = load_training_data(training_file)
    assert (data.stages, data.parts, len(data.train), len(data.test)) == (2, 2, 2, 2)
    card = train_planner(data, tmp_path, _settings(epochs=40, batch_size=1, learning_rate=3e-3))
    log = (tmp_path / "pliers.csv").read_text().splitlines()
    header = log[0].split(",")
    rows = [dict(zip(header, line.split(","), strict=True)) for line in log[1:]]
    assert len(rows) == 40
    assert float(rows[-1]["train_loss"]) < 0.5 * float(rows[0]["train_loss"])
    assert card["category"] == "pliers" and card["hand"] == "builtin right"
    assert card["epochs"] == 40 and card["data"]["sha256"] == data.digest
    assert 0.0 <= card["validation"]["flag_accuracy"] <= 1.0
    model, loaded_card = load_planner(
        tmp_path / "pliers.pt", category="pliers", hand="builtin right"
    )
    assert loaded_card["validation"] == card["validation"]
    batch = data.batch(data.test)
    again = load_planner(tmp_path / "pliers.json")[0]
    torch.testing.assert_close(_run(model, batch)[0].start, _run(again, batch)[0].start)
    with pytest.raises(ModelFileError, match="plans for 'pliers', not 'laptop'"):
        load_planner(tmp_path / "pliers.pt", category="laptop")
    with pytest.raises(ModelFileError, match="trained with the 'builtin right' hand"):
        load_planner(tmp_path / "pliers.pt", hand="mano right")
    card_path = tmp_path / "pliers.json"
    stale = json.loads(card_path.read_text())
    stale["planner_version"] = 0
    card_path.write_text(json.dumps(stale))
    with pytest.raises(ModelFileError, match="version 0 planner"):
        load_planner(card_path)


def test_the_same_seed_trains_the_same_weights(training_file, tmp_path):
    data = load_training_data(training_file)
    train_planner(data, tmp_path / "a", _settings(epochs=2))
    train_planner(data, tmp_path / "b", _settings(epochs=2))
    a = torch.load(tmp_path / "a" / "pliers.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "pliers.pt", weights_only=True)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_default_sized_checkpoint_is_at_most_10_mb():
    for stages, parts in ((3, 2), (2, 1)):
        model = CamsCvae(PlannerConfig(stages, parts))
        assert sum(p.numel() for p in model.parameters()) * 4 <= 10 * 2**20


def _cli_settings(epochs):
    """What `cams train` below runs with (the reference runs are made in this process)."""
    return TrainSettings(
        epochs=epochs,
        batch_size=2,
        learning_rate=1e-3,
        widths=planner_widths(16),
        kl_warmup_epochs=20,
    )


def _train_command(data, out, epochs, *extra):
    return [
        sys.executable, "-c", "from cli.main import main; main()", "train", "--category",
        "pliers", "--data", str(data), "--out", str(out), "--epochs", str(epochs),
        "--batch-size", "2", "--lr", "1e-3", "--width", "16", *extra,
    ]  # fmt: skip


def test_a_run_killed_and_resumed_ends_with_the_uninterrupted_weights(training_file, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    whole = tmp_path / "whole"
    data = load_training_data(training_file)
    train_planner(data, whole, _cli_settings(12))
    cut = tmp_path / "cut"
    proc = subprocess.Popen(_train_command(training_file, cut, 12), env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    log = cut / "pliers.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if log.is_file() and len(log.read_text().splitlines()) >= 3:  # header + 2 epochs
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(log.read_text().splitlines()) - 1
    assert 2 <= done < 12, "the run was not cut in the middle"
    assert not (cut / "pliers.pt").exists()
    train_planner(data, cut, _cli_settings(12), resume=True)
    a = torch.load(whole / "pliers.pt", weights_only=True)
    b = torch.load(cut / "pliers.pt", weights_only=True)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_two_gloo_processes_train_the_weights_of_one(training_file, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    single, double = tmp_path / "one", tmp_path / "two"
    train_planner(load_training_data(training_file), single, _cli_settings(2))
    command = _train_command(training_file, double, 2)
    torchrun = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node",
        "2",
    ]
    command = [*torchrun, "-m", "cli.main", *command[3:]]
    result = subprocess.run(command, env=env, cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    a = torch.load(single / "pliers.pt", weights_only=True)
    b = torch.load(double / "pliers.pt", weights_only=True)
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=1e-4, atol=1e-6)


def test_valid_samples_need_a_target_on_every_moving_part():
    logits = -torch.ones(3, 3, 2, 5)
    logits[0, 2, 1, 0] = 1.0  # a finger on part 1 at the end of stage 1
    logits[1, 2, 0, 0] = 1.0  # only on part 0
    moving = np.array([[False, False], [False, True]])
    assert valid_samples(logits, moving).tolist() == [True, False, False]


def test_the_mode_classifier_tells_the_data_s_modes_apart(training_file):
    data = load_training_data(training_file)
    classifier = ModeClassifier.fit(data)
    targets = data.arrays["targets"][torch.as_tensor(data.test)].numpy()
    labels = classifier.classify(targets[..., 0], targets[..., 1:4])
    assert labels == [data.modes[i] for i in data.test]


def test_cams_train_refuses_bad_input_in_one_sentence(training_file, tmp_path):
    runner = CliRunner()
    pliers = ["--category", "pliers", "--data", str(training_file), "--out", str(tmp_path)]
    cases = [
        ["--category", "teapot", "--data", str(training_file), "--out", str(tmp_path)],
        ["--category", "laptop", "--data", str(training_file), "--out", str(tmp_path)],
        ["--category", "pliers", "--data", str(tmp_path / "none.npz"), "--out", str(tmp_path)],
        [*pliers, "--device", "tpu"],
        [*pliers, "--schedule", "step"],
    ]
    for args in cases:
        result = runner.invoke(app, ["train", *args])
        assert result.exit_code == 2, result.output
        assert "Traceback" not in result.output
    not_training = tmp_path / "motion.npz"
    np.savez(not_training, x=np.zeros(3))
    result = runner.invoke(
        app, ["train", "--category", "pliers", "--data", str(not_training), "--out", str(tmp_path)]
    )
    assert result.exit_code == 2 and "not a CAMS training file" in result.output
    assert not list(tmp_path.glob("*.pt"))


def test_the_shipped_planners_load_fit_in_10_mb_and_say_what_they_are():
    cards = sorted(pretrained_dir().glob("*.json"))
    assert cards, "the package ships pretrained planners"
    for card_path in cards:
        model, card = load_planner(category=card_path.stem, hand="builtin right")
        assert card_path.with_suffix(".pt").stat().st_size <= 10 * 2**20
        assert card["stages"] and len(card["parts"]) == model.config.parts
        assert len(card["stages"]) == model.config.stages
        batch = _random_batch(model.config.stages, model.config.parts, b=2)
        out = _run(model, batch, times=torch.linspace(0, 1, 5))[0]
        assert torch.isfinite(out.start).all() and torch.isfinite(out.target_logits).all()


def test_bad_settings_are_refused(training_file, tmp_path):
    data = load_training_data(training_file)
    with pytest.raises(InvalidInputError):
        train_planner(data, tmp_path, _settings(epochs=0))
    with pytest.raises(InvalidInputError, match="schedule"):
        train_planner(data, tmp_path, _settings(schedule="step"))
    with pytest.raises(InvalidInputError, match="settings or data"):
        train_planner(data, tmp_path, _settings(epochs=1))
        train_planner(data, tmp_path, _settings(epochs=2, seed=5), resume=True)


def test_cams_train_all_trains_the_categories_it_has_data_for(training_file, tmp_path):
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / "pliers.npz").write_bytes(training_file.read_bytes())
    np.savez(folder / "other.npz", x=np.zeros(2))  # not a training file: passed over
    args = ["train", "--category", "all", "--data", str(folder), "--out", str(tmp_path / "runs")]
    result = CliRunner().invoke(app, [*args, "--epochs", "1", "--width", "16", "--batch-size", "2"])
    assert result.exit_code == 0, result.output
    assert "skipping laptop: no training file" in result.output
    assert sorted(p.name for p in (tmp_path / "runs").glob("*.json")) == ["pliers.json"]
    assert load_planner(tmp_path / "runs" / "pliers.pt", category="pliers")[1]["epochs"] == 1
