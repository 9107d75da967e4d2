"""`cams synthesize --batch FILE --ray auto` and `cams benchmark --ray auto`: the requests as Ray
tasks on a local Ray give the files local workers give; a failing request is one sentence, the
others still written."""

import json

import pytest
from typer.testing import CliRunner

from cli.main import app

ray = pytest.importorskip("ray", reason="Ray is a test extra (pip install -e '.[test]')")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_batch_on_ray_writes_what_local_workers_write(local_ray, tmp_path):
    batch = tmp_path / "batch.json"
    batch.write_text(
        json.dumps(
            [
                {"object": "laptop:485623", "seed": 2},
                {"object": "pliers:550173", "goals": "missing.json"},
            ]
        )
    )
    outputs = {}
    for where, extra in (("local", ["--workers", "2"]), ("ray", ["--ray", "auto"])):
        result = CliRunner().invoke(
            app,
            ["synthesize", "--batch", str(batch), "--out", str(tmp_path / where),
             "--effort", "0.02", "--no-preview", *extra],
        )  # fmt: skip
        assert result.exit_code == 2, result.output
        assert "missing.json" in result.output and "1 of 2 requests failed" in result.output
        outputs[where] = _files(tmp_path / where)
    assert list(outputs["ray"]) == ["laptop-485623-cams-s2.npz"]
    assert outputs["ray"] == outputs["local"]


def test_a_benchmark_on_ray_writes_what_local_workers_write(local_ray, tmp_path):
    outputs = {}
    for where, extra in (("local", ["--workers", "1"]), ("ray", ["--ray", "auto"])):
        result = CliRunner().invoke(
            app,
            ["benchmark", "--categories", "pliers", "--instances", "1", "--samples", "1",
             "--methods", "cams-,grasptta", "--out", str(tmp_path / where), *extra],
        )  # fmt: skip
        assert result.exit_code == 0, result.output
        outputs[where] = _files(tmp_path / where / "motions")
        table = json.loads((tmp_path / where / "table.json").read_text())["table"]
        outputs[where]["table"] = json.dumps(table, sort_keys=True).encode()
    assert len(outputs["ray"]) == 3  # two motions and the table
    assert outputs["ray"] == outputs["local"]
