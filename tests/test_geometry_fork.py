"""The engine in forked processes: multiprocessing's fork pools and torch DataLoader workers.

A forked child inherits the engine's thread pool without its threads; before the engine
rebuilt its pool per process, any batch of 512 points or more hung the child forever. Each
test waits with a timeout, so a regression fails instead of hanging the suite.
"""

import multiprocessing
from functools import cache

import numpy as np
import pytest
import torch
from conftest import torus

from cams.geometry import Mesh, num_threads, set_num_threads
from cams.geometry.sampling import sample_query_points

#: Points per batch: at least the engine's parallel threshold (512).
BATCH = 2000
#: Seconds a child may take for a batch of milliseconds before it counts as hung.
CHILD_TIMEOUT = 60

# Python 3.12+ warns when a process with threads forks; forking such a process is the point.
pytestmark = [
    pytest.mark.timeout(120),
    pytest.mark.filterwarnings("ignore:This process .* is multi-threaded:DeprecationWarning"),
]


@cache
def ring() -> tuple[Mesh, np.ndarray]:
    """A torus and query points, built in the parent: forked children inherit both."""
    v, f = torus()
    return Mesh(v, f), sample_query_points(v, f, BATCH, seed=11)


def child_distances(rows: slice) -> tuple[int, np.ndarray]:
    """In a child: the engine's thread count and the distances of the points in ``rows``."""
    mesh, points = ring()
    return num_threads(), mesh.signed_distance(points[rows]).distance


def run_in_fork_pool() -> list[tuple[int, np.ndarray]]:
    """Each of two forked workers answers a full batch (and a few small ones)."""
    context = multiprocessing.get_context("fork")
    with context.Pool(2) as pool:
        pending = pool.map_async(child_distances, [slice(None), slice(0, 10), slice(None)])
        return pending.get(timeout=CHILD_TIMEOUT)


@pytest.fixture
def two_threads():
    set_num_threads(2)
    try:
        yield
    finally:
        set_num_threads(0)


def test_fork_pool_after_the_parent_ran_a_batch(two_threads):
    mesh, points = ring()
    expected = mesh.signed_distance(points).distance  # the parent's pool is built and running
    results = run_in_fork_pool()
    for threads, distance in (results[0], results[2]):
        assert threads == 2
        np.testing.assert_array_equal(distance, expected)
    np.testing.assert_array_equal(results[1][1], expected[:10])
    # The parent's own pool still answers.
    np.testing.assert_array_equal(mesh.signed_distance(points).distance, expected)


def test_fork_pool_after_the_parent_only_set_the_thread_count():
    mesh, points = ring()
    expected = mesh.signed_distance(points).distance
    set_num_threads(2)  # then fork at once: no batch since
    try:
        results = run_in_fork_pool()
    finally:
        set_num_threads(0)
    for threads, distance in (results[0], results[2]):
        assert threads == 2
        np.testing.assert_array_equal(distance, expected)


class EngineDataset(torch.utils.data.Dataset):
    """Item i: the signed distances of the ring's points, shifted by i millimetres."""

    def __len__(self) -> int:
        return 4

    def __getitem__(self, index: int) -> np.ndarray:
        mesh, points = ring()
        return mesh.signed_distance(points + 1e-3 * index).distance


def test_torch_dataloader_workers_call_the_engine(two_threads):
    mesh, points = ring()
    expected = [mesh.signed_distance(points + 1e-3 * i).distance for i in range(4)]
    # Workers forked (Linux's default before Python 3.14, named here); timeout: fail, not hang.
    loader = torch.utils.data.DataLoader(
        EngineDataset(),
        batch_size=None,
        num_workers=2,
        multiprocessing_context="fork",
        timeout=CHILD_TIMEOUT,
    )
    got = [batch.numpy() for batch in loader]
    assert len(got) == 4
    for distance, want in zip(got, expected, strict=True):
        np.testing.assert_array_equal(distance, want)
