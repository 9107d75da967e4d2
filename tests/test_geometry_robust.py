"""Winding-number sign on damaged meshes: holes and flipped faces."""

import numpy as np
import pytest
from conftest import torus, ycb

from cams.geometry import Mesh
from cams.geometry.sampling import sample_query_points


def _punch_hole(v, f, share, seed):
    """Remove the faces nearest a random surface point, `share` of them in all."""
    rng = np.random.default_rng(seed)
    centroids = v[f].mean(axis=1)
    centre = centroids[rng.integers(len(f))]
    order = np.argsort(np.linalg.norm(centroids - centre, axis=1))
    return np.delete(f, order[: int(share * len(f))], axis=0)


def _flip_some(f, share, seed):
    rng = np.random.default_rng(seed)
    flipped = f.copy()
    ids = rng.choice(len(f), size=int(share * len(f)), replace=False)
    flipped[ids] = flipped[ids][:, ::-1]
    return flipped


MESHES = {"torus": torus, "ycb_pitcher": lambda: ycb("019_pitcher_base")}


@pytest.mark.parametrize("name", sorted(MESHES))
@pytest.mark.parametrize("damage", ["hole_1pct", "flip_1pct"])
def test_winding_mode_classifies_damaged_meshes_like_the_intact_one(name, damage):
    v, f = MESHES[name]()
    points = sample_query_points(v, f, 20_000, seed=7)
    intact = Mesh(v, f).signed_distance(points).distance < 0
    damaged_faces = (
        _punch_hole(v, f, 0.01, seed=1) if damage == "hole_1pct" else _flip_some(f, 0.01, seed=1)
    )
    damaged = Mesh(v, damaged_faces)
    assert not (damaged.is_closed and damaged.is_oriented)
    inside = damaged.signed_distance(points, sign="winding").distance < 0
    agreement = np.mean(inside == intact)
    assert agreement >= 0.99, f"{name} {damage}: {agreement:.4f}"


def test_winding_mode_handles_overlapping_parts():
    """Two interpenetrating tori as one mesh: pseudo-normals fail in the overlap, winding not."""
    v, f = torus()
    shifted = v + np.array([0.05, 0.0, 0.0])
    both_v = np.concatenate([v, shifted])
    both_f = np.concatenate([f, f + len(v)])
    points = sample_query_points(both_v, both_f, 20_000, seed=8)
    truth = (Mesh(v, f).signed_distance(points).distance < 0) | (
        Mesh(shifted, f).signed_distance(points).distance < 0
    )
    inside = Mesh(both_v, both_f).signed_distance(points, sign="winding").distance < 0
    assert np.mean(inside == truth) >= 0.999
