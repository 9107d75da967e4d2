"""The BVH's closest-point search: answers that do not depend on the order it visits faces in."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from cams.geometry import Mesh


@pytest.mark.parametrize("seed", [15532, 3, 77])
def test_near_ties_pick_the_same_face_after_a_rigid_motion(seed):
    """Seed 15532 puts point 60 as near a face's interior as its neighbour's edge (within one
    ulp): which face wins decided its normal, and the order the rotated mesh's tree visited the
    two used to flip it (the normals then differ by 2 degrees)."""
    rng = np.random.default_rng(seed)
    tm = trimesh.creation.capsule(height=rng.uniform(0.05, 0.3), radius=rng.uniform(0.01, 0.1))
    points = rng.uniform(-0.4, 0.4, size=(500, 3))
    rotation = Rotation.random(random_state=seed).as_matrix()
    translation = rng.uniform(-1, 1, size=3)
    before = Mesh(tm.vertices, tm.faces).signed_distance(points)
    moved = Mesh(tm.vertices @ rotation.T + translation, tm.faces)
    after = moved.signed_distance(points @ rotation.T + translation)
    np.testing.assert_array_equal(after.face, before.face)
    np.testing.assert_allclose(after.normal, before.normal @ rotation.T, atol=1e-9)
