"""`make_dataset(ray=...)`: the instances as Ray tasks on a local Ray, the same files as local
workers write; a failing task is one sentence naming its instance."""

import pytest

from cams.dataset.storage import DatasetParameters, make_dataset

ray = pytest.importorskip("ray", reason="Ray is a test extra (pip install -e '.[test]')")

#: Two laptop instances, two sequences each, few fit steps (as tests/test_dataset_storage.py).
TINY = DatasetParameters(
    categories=("laptop",), train_instances=1, test_instances=1, sequences=2, effort=0.05
)


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_tasks_write_the_same_files_as_local_workers(local_ray, tmp_path):
    local = make_dataset(tmp_path / "local", TINY, workers=2)
    on_ray = make_dataset(tmp_path / "ray", TINY, ray="auto")
    assert local.complete and on_ray.complete and on_ray.made == 4 and not on_ray.errors
    assert on_ray.workers == 0
    assert _files(tmp_path / "ray") == _files(tmp_path / "local")
    assert not (tmp_path / "ray" / ".progress").exists()


def test_a_failing_task_is_one_sentence_naming_its_instance(local_ray, tmp_path):
    # MANO asked for where there is none: each task fails in its worker.
    params = DatasetParameters(
        categories=("laptop",), train_instances=1, test_instances=0, sequences=1, hand="mano",
        effort=0.05,
    )  # fmt: skip
    report = make_dataset(tmp_path / "data", params, ray="auto", mano_dir=tmp_path)
    assert not report.complete and report.made == 0
    (error,) = report.errors
    assert error.item.startswith("laptop-train-i") and error.item in error.message
    assert "MANO" in error.message and "\n" not in error.message
