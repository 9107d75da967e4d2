"""The BVH's closest-point search: answers that do not depend on the order it visits faces in."""

import numpy as np
import pytest
from conftest import capsule_before_and_after_a_rigid_motion


@pytest.mark.parametrize("seed", [15532, 3, 77])
def test_near_ties_pick_the_same_face_after_a_rigid_motion(seed):
    """Seed 15532 puts point 60 as near a face's interior as its neighbour's edge (within one
    ulp): which face wins decided its normal, and the order the rotated mesh's tree visited the
    two used to flip it (the normals then differ by 2 degrees)."""
    before, after, rotation = capsule_before_and_after_a_rigid_motion(seed)
    np.testing.assert_array_equal(after.face, before.face)
    np.testing.assert_allclose(after.normal, before.normal @ rotation.T, atol=1e-9)
