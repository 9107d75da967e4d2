"""The differentiable signed distance for torch."""

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from cams.errors import DTypeError, InvalidInputError, ShapeError
from cams.geometry import Mesh, signed_distance_torch


@pytest.fixture(scope="module")
def ball():
    tm = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    return Mesh(tm.vertices, tm.faces)


def _poses(frames, seed):
    rng = np.random.default_rng(seed)
    m = np.tile(np.eye(4), (frames, 1, 1))
    m[:, :3, :3] = Rotation.random(frames, random_state=seed).as_matrix()
    m[:, :3, 3] = rng.uniform(-0.5, 0.5, size=(frames, 3))
    return m


def test_gradcheck_outside_a_convex_mesh(ball):
    # Outside a convex polyhedron the distance is continuously differentiable.
    rng = np.random.default_rng(0)
    d = rng.normal(size=(2, 6, 3))
    points = d / np.linalg.norm(d, axis=-1, keepdims=True) * rng.uniform(0.12, 0.3, (2, 6, 1))
    poses = _poses(2, 1)
    world = np.einsum("tij,tnj->tni", poses[:, :3, :3], points) + poses[:, None, :3, 3]
    x = torch.tensor(world, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(
        lambda p: signed_distance_torch(ball, p, poses), (x,), eps=1e-6, atol=1e-6
    )


def test_gradient_inside_points_out_along_the_closest_direction(ball):
    points = torch.tensor(
        [[0.0, 0.0, 0.05], [0.07, 0.0, 0.0]], dtype=torch.float64, requires_grad=True
    )
    sd = signed_distance_torch(ball, points)
    assert (sd < 0).all()
    sd.sum().backward()
    np.testing.assert_allclose(torch.linalg.norm(points.grad, dim=1).numpy(), 1.0, atol=1e-12)
    radial = points.detach() / torch.linalg.norm(points.detach(), dim=1, keepdim=True)
    assert ((points.grad * radial).sum(dim=1) > 0.95).all()


def test_descent_on_penetration_pushes_points_out(ball):
    rng = np.random.default_rng(3)
    points = torch.tensor(rng.uniform(-0.05, 0.05, size=(1, 50, 3)), requires_grad=True)
    optimiser = torch.optim.SGD([points], lr=0.5)
    for _ in range(60):
        optimiser.zero_grad()
        loss = torch.relu(-signed_distance_torch(ball, points)).sum()
        loss.backward()
        optimiser.step()
    final = signed_distance_torch(ball, points.detach())
    assert (final > -1e-3).all()


def test_float32_and_shapes_are_preserved(ball):
    p = torch.zeros(3, 4, 3, dtype=torch.float32)
    out = signed_distance_torch(ball, p, _poses(3, 5))
    assert out.shape == (3, 4) and out.dtype == torch.float32
    assert signed_distance_torch(ball, torch.zeros(4, 3)).shape == (4,)


def test_bad_inputs_raise_typed_errors(ball):
    with pytest.raises(DTypeError, match=r"torch\.Tensor"):
        signed_distance_torch(ball, np.zeros((2, 3)))
    with pytest.raises(DTypeError, match="floating"):
        signed_distance_torch(ball, torch.zeros(2, 3, dtype=torch.int64))
    with pytest.raises(ShapeError, match=r"\(T, N, 3\)"):
        signed_distance_torch(ball, torch.zeros(2, 2, 2))
    with pytest.raises(InvalidInputError, match="NaN"):
        signed_distance_torch(ball, torch.tensor([[np.nan, 0.0, 0.0]]))
    with pytest.raises(InvalidInputError, match="rigid"):
        signed_distance_torch(ball, torch.zeros(1, 2, 3), 2 * np.eye(4)[None])
    with pytest.raises(ShapeError):
        signed_distance_torch(ball, torch.zeros(2, 2, 3), _poses(3, 0))
    with pytest.raises(InvalidInputError, match="detach"):
        signed_distance_torch(ball, torch.zeros(1, 2, 3), torch.eye(4, requires_grad=True)[None])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_points_give_cuda_distances_and_gradients(ball):
    points = torch.tensor([[[0.0, 0.0, 0.2], [0.05, 0.0, 0.0]]], device="cuda", requires_grad=True)
    sd = signed_distance_torch(ball, points)
    assert sd.device.type == "cuda"
    sd.sum().backward()
    assert points.grad.device.type == "cuda" and torch.isfinite(points.grad).all()
