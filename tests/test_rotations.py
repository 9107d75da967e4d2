"""cams.rotations against scipy's Rotation (an independent implementation), on every backend."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation, Slerp

from cams import rotations as rot
from cams.errors import DTypeError, ShapeError

# (name, convert an array to the backend, tolerance of the results)
BACKENDS = {
    "numpy": (lambda a: np.asarray(a, dtype=np.float64), 1e-12),
    "torch64": (lambda a: torch.tensor(a, dtype=torch.float64), 1e-12),
    "torch32": (lambda a: torch.tensor(a, dtype=torch.float32), 2e-6),
}
BATCHES = [(), (7,), (2, 5)]
AXIS = np.array([1.0, -2.0, 3.0]) / np.sqrt(14.0)


@pytest.fixture(params=list(BACKENDS))
def backend(request):
    convert, tol = BACKENDS[request.param]
    return request.param, convert, tol


def _numpy(value):
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().double().numpy()
    assert isinstance(value, np.ndarray)
    return value


def _check_kind(result, name):
    """The result is of the input's library and precision."""
    if name == "numpy":
        assert isinstance(result, np.ndarray) and result.dtype == np.float64
    else:
        assert isinstance(result, torch.Tensor)
        assert result.dtype == (torch.float64 if name == "torch64" else torch.float32)


def _random(batch, seed=0):
    """(*batch) scipy rotations, uniform on SO(3)."""
    n = int(np.prod(batch)) if batch else 1
    r = Rotation.random(n, random_state=seed)
    return r, (lambda a, tail: a.reshape(*batch, *tail))


@pytest.mark.parametrize("batch", BATCHES)
def test_axis_angle_to_matrix_matches_scipy(backend, batch):
    name, convert, tol = backend
    r, shape = _random(batch)
    result = rot.axis_angle_to_matrix(convert(shape(r.as_rotvec(), (3,))))
    _check_kind(result, name)
    assert result.shape == (*batch, 3, 3)
    np.testing.assert_allclose(_numpy(result), shape(r.as_matrix(), (3, 3)), atol=tol)


@pytest.mark.parametrize("batch", BATCHES)
def test_matrix_to_axis_angle_matches_scipy(backend, batch):
    name, convert, tol = backend
    r, shape = _random(batch, seed=1)
    result = rot.matrix_to_axis_angle(convert(shape(r.as_matrix(), (3, 3))))
    _check_kind(result, name)
    assert result.shape == (*batch, 3)
    np.testing.assert_allclose(_numpy(result), shape(r.as_rotvec(), (3,)), atol=10 * tol)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2])
def test_matrix_to_axis_angle_near_zero(backend, angle):
    _, convert, tol = backend
    matrix = Rotation.from_rotvec(AXIS * angle).as_matrix()
    result = _numpy(rot.matrix_to_axis_angle(convert(matrix)))
    np.testing.assert_allclose(result, AXIS * angle, rtol=10 * tol, atol=10 * tol * angle + 1e-300)
    assert np.isfinite(result).all()


@pytest.mark.parametrize("gap", [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_matrix_to_axis_angle_near_pi(backend, gap):
    """Near a half turn the axis is still exact (a trace-based formula loses it as 1/sin)."""
    name, convert, tol = backend
    angle = np.pi - gap
    matrix = Rotation.from_rotvec(AXIS * angle).as_matrix()
    result = _numpy(rot.matrix_to_axis_angle(convert(matrix)))
    np.testing.assert_allclose(np.linalg.norm(result), angle, atol=10 * tol)
    # At pi (to the input's precision) both signs of the axis are the same rotation.
    ambiguous = gap < (1e-4 if name == "torch32" else 1e-14)
    sign = -1.0 if ambiguous and result @ AXIS < 0 else 1.0
    np.testing.assert_allclose(result, sign * AXIS * angle, atol=10 * tol)
    np.testing.assert_allclose(_numpy(rot.axis_angle_to_matrix(convert(result))), matrix, atol=tol)


def test_axis_angle_round_trips(backend):
    name, convert, tol = backend
    rng = np.random.default_rng(2)
    axes = rng.normal(size=(50, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([[0.0, 1e-8, np.pi - 1e-7], rng.uniform(0, np.pi - 1e-3, 47)])
    vectors = axes * angles[:, None]
    back = _numpy(rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(convert(vectors))))
    # pi - 1e-7 is pi in float32: there both signs of the axis are the same rotation (which
    # one comes back depends on the CPU's float32 kernels).
    if name == "torch32" and back[2] @ vectors[2] < 0:
        back[2] = -back[2]
    np.testing.assert_allclose(back, vectors, atol=100 * tol)
    # Angles above pi come back as the same rotation with the complementary angle.
    big = axes * rng.uniform(np.pi + 0.1, 6.0, 50)[:, None]
    matrix = rot.axis_angle_to_matrix(convert(big))
    again = rot.axis_angle_to_matrix(rot.matrix_to_axis_angle(matrix))
    np.testing.assert_allclose(_numpy(again), _numpy(matrix), atol=10 * tol)
    assert (np.linalg.norm(_numpy(rot.matrix_to_axis_angle(matrix)), axis=1) <= np.pi + tol).all()


def test_axis_angle_to_matrix_is_orthonormal(backend):
    _, convert, tol = backend
    vectors = np.random.default_rng(3).normal(scale=2.0, size=(100, 3))
    m = _numpy(rot.axis_angle_to_matrix(convert(vectors)))
    np.testing.assert_allclose(
        m @ m.transpose(0, 2, 1), np.broadcast_to(np.eye(3), m.shape), atol=tol
    )
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=tol)


@pytest.mark.parametrize("batch", BATCHES)
def test_rpy_matches_scipy(backend, batch):
    """URDF's rpy is scipy's extrinsic "xyz": R = Rz(yaw) Ry(pitch) Rx(roll)."""
    name, convert, tol = backend
    r, shape = _random(batch, seed=4)
    rpy = r.as_euler("xyz")
    matrix = rot.rpy_to_matrix(convert(shape(rpy, (3,))))
    _check_kind(matrix, name)
    np.testing.assert_allclose(_numpy(matrix), shape(r.as_matrix(), (3, 3)), atol=tol)
    back = rot.matrix_to_rpy(convert(shape(r.as_matrix(), (3, 3))))
    assert back.shape == (*batch, 3)
    np.testing.assert_allclose(_numpy(back), shape(rpy, (3,)), atol=100 * tol)


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, -np.pi / 2 + 1e-7])
def test_matrix_to_rpy_at_gimbal_lock(backend, pitch):
    _, convert, tol = backend
    matrix = Rotation.from_euler("xyz", [0.4, pitch, -1.1]).as_matrix()
    rpy = rot.matrix_to_rpy(convert(matrix))
    np.testing.assert_allclose(_numpy(rot.rpy_to_matrix(rpy)), matrix, atol=10 * tol)
    np.testing.assert_allclose(_numpy(rpy)[1], pitch, atol=1e-3)


@pytest.mark.parametrize("batch", BATCHES)
def test_rotation_6d_is_the_first_two_columns(backend, batch):
    name, convert, tol = backend
    r, shape = _random(batch, seed=5)
    matrix = shape(r.as_matrix(), (3, 3))
    six = rot.matrix_to_rotation_6d(convert(matrix))
    _check_kind(six, name)
    np.testing.assert_allclose(_numpy(six)[..., :3], matrix[..., :, 0], atol=tol)
    np.testing.assert_allclose(_numpy(six)[..., 3:], matrix[..., :, 1], atol=tol)
    np.testing.assert_allclose(_numpy(rot.rotation_6d_to_matrix(six)), matrix, atol=tol)


def test_rotation_6d_to_matrix_is_gram_schmidt(backend):
    """Rescaling the first column and adding it to the second does not change the rotation."""
    _, convert, tol = backend
    matrix = Rotation.random(20, random_state=6).as_matrix()
    c0, c1 = matrix[..., :, 0], matrix[..., :, 1]
    skewed = np.concatenate([2.5 * c0, 0.3 * c1 - 4.0 * c0], axis=-1)
    np.testing.assert_allclose(_numpy(rot.rotation_6d_to_matrix(convert(skewed))), matrix, atol=tol)
    # A degenerate input stays finite.
    degenerate = rot.rotation_6d_to_matrix(convert(np.zeros(6)))
    assert np.isfinite(_numpy(degenerate)).all()


def test_poses_match_scipy(backend):
    name, convert, tol = backend
    r = Rotation.random(6, random_state=7)
    position = np.random.default_rng(7).normal(size=(6, 3))
    pose = rot.pose_from_axis_angle(convert(r.as_rotvec()), convert(position))
    _check_kind(pose, name)
    expected = np.tile(np.eye(4), (6, 1, 1))
    expected[:, :3, :3] = r.as_matrix()
    expected[:, :3, 3] = position
    np.testing.assert_allclose(_numpy(pose), expected, atol=tol)
    np.testing.assert_allclose(
        _numpy(rot.compose_pose(convert(r.as_matrix()), position)), expected, atol=tol
    )
    axis_angle, back = rot.pose_to_axis_angle(pose)
    np.testing.assert_allclose(_numpy(axis_angle), r.as_rotvec(), atol=10 * tol)
    np.testing.assert_allclose(_numpy(back), position, atol=tol)
    # The paper's raw 6-number part pose: axis-angle, then translation.
    single = rot.pose_from_axis_angle([0.0, 0.0, np.pi / 2], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(single[:3, 3], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(single[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("weight", [0.0, 0.25, 0.5, 0.9, 1.0])
def test_interpolate_rotation_matches_scipy_slerp(backend, weight):
    name, convert, tol = backend
    ends = Rotation.random(2 * 8, random_state=8)
    start, end = ends[:8], ends[8:]
    expected = np.stack(
        [
            Slerp([0.0, 1.0], Rotation.concatenate([start[i], end[i]]))(weight).as_matrix()
            for i in range(8)
        ]
    )
    result = rot.interpolate_rotation(convert(start.as_matrix()), convert(end.as_matrix()), weight)
    _check_kind(result, name)
    np.testing.assert_allclose(_numpy(result), expected, atol=10 * tol)


def test_interpolate_rotation_takes_a_weight_per_item(backend):
    _, convert, tol = backend
    start = Rotation.random(5, random_state=9)
    step = Rotation.from_rotvec(np.tile(AXIS * 2.0, (5, 1)))
    weights = np.linspace(0.0, 1.0, 5)
    result = rot.interpolate_rotation(
        convert(start.as_matrix()), convert((start * step).as_matrix()), convert(weights)
    )
    expected = (start * Rotation.from_rotvec(AXIS * 2.0 * weights[:, None])).as_matrix()
    np.testing.assert_allclose(_numpy(result), expected, atol=10 * tol)


def test_angular_displacement_is_the_world_frame_rotation_vector(backend):
    name, convert, tol = backend
    r0, r1 = Rotation.random(10, random_state=10), Rotation.random(10, random_state=11)
    omega = rot.angular_displacement(convert(r0.as_matrix()), convert(r1.as_matrix()))
    _check_kind(omega, name)
    np.testing.assert_allclose(_numpy(omega), (r1 * r0.inv()).as_rotvec(), atol=10 * tol)
    moved = rot.axis_angle_to_matrix(omega) @ convert(r0.as_matrix())
    np.testing.assert_allclose(_numpy(moved), r1.as_matrix(), atol=10 * tol)


def test_gradcheck_axis_angle_to_matrix():
    vectors = torch.tensor(np.random.default_rng(12).normal(size=(4, 3)), requires_grad=True)
    assert torch.autograd.gradcheck(rot.axis_angle_to_matrix, (vectors,))
    # At and near zero the series terms keep the gradient exact (no 0/0).
    for scale in (0.0, 1e-5):
        tiny = torch.full((2, 3), scale, dtype=torch.float64, requires_grad=True)
        assert torch.autograd.gradcheck(rot.axis_angle_to_matrix, (tiny,))


def test_gradcheck_matrix_to_axis_angle():
    rng = np.random.default_rng(13)
    axes = rng.normal(size=(6, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    vectors = axes * rng.uniform(0.2, 2.8, 6)[:, None]  # away from 0 and pi (and pivot ties)
    matrices = torch.tensor(Rotation.from_rotvec(vectors).as_matrix(), requires_grad=True)
    assert torch.autograd.gradcheck(rot.matrix_to_axis_angle, (matrices,))
    identity = torch.eye(3, dtype=torch.float64).repeat(2, 1, 1).requires_grad_()
    assert torch.autograd.gradcheck(rot.matrix_to_axis_angle, (identity,))
    # Through the composition, the gradient is the identity's.
    v = torch.tensor(vectors, requires_grad=True)
    assert torch.autograd.gradcheck(
        lambda x: rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(x)), (v,)
    )


def test_gradcheck_rotation_6d_to_matrix():
    six = torch.tensor(np.random.default_rng(14).normal(size=(3, 6)), requires_grad=True)
    assert torch.autograd.gradcheck(rot.rotation_6d_to_matrix, (six,))


def test_torch_keeps_the_device():
    devices = ["meta"] + (["cuda"] if torch.cuda.is_available() else [])
    for device in devices:
        vectors = torch.zeros(4, 3, device=device)
        matrix = rot.axis_angle_to_matrix(vectors)
        assert matrix.device.type == device and matrix.shape == (4, 3, 3)
        assert rot.matrix_to_axis_angle(matrix).device.type == device
        pose = rot.compose_pose(matrix, [[0.0, 0.0, 1.0]] * 4)
        assert pose.device.type == device and pose.shape == (4, 4, 4)


def test_mixed_inputs_follow_the_tensor():
    start = np.eye(3)
    end = torch.tensor(Rotation.from_rotvec([0.0, 0.0, 1.0]).as_matrix(), dtype=torch.float32)
    result = rot.interpolate_rotation(start, end, 0.5)
    assert isinstance(result, torch.Tensor) and result.dtype == torch.float32
    torch.testing.assert_close(
        result, torch.tensor(Rotation.from_rotvec([0.0, 0.0, 0.5]).as_matrix(), dtype=torch.float32)
    )
    # Integers and nested lists are numbers too.
    np.testing.assert_allclose(rot.axis_angle_to_matrix([0, 0, 0]), np.eye(3))
    assert rot.axis_angle_to_matrix(torch.zeros(3, dtype=torch.int64)).is_floating_point()


@pytest.mark.parametrize(
    ("function", "args"),
    [
        (rot.axis_angle_to_matrix, (np.zeros(4),)),
        (rot.matrix_to_axis_angle, (np.zeros((3, 4)),)),
        (rot.matrix_to_axis_angle, (np.zeros(9),)),
        (rot.rpy_to_matrix, (torch.zeros(2),)),
        (rot.matrix_to_rpy, (torch.zeros(2, 3),)),
        (rot.matrix_to_rotation_6d, (np.zeros((2, 2)),)),
        (rot.rotation_6d_to_matrix, (np.zeros((5, 3)),)),
        (rot.compose_pose, (np.eye(3), np.zeros(4))),
        (rot.compose_pose, (np.zeros((2, 3, 3)), np.zeros((3, 3)))),
        (rot.pose_to_axis_angle, (np.eye(3),)),
        (rot.interpolate_rotation, (np.eye(3), np.eye(4), 0.5)),
        (rot.angular_displacement, (np.eye(3), np.zeros(3))),
    ],
)
def test_wrong_shapes_raise_shape_error(function, args):
    with pytest.raises(ShapeError, match="must have shape"):
        function(*args)


@pytest.mark.parametrize(
    "value", [["a", "b", "c"], [True, False, True], np.array([1j, 0, 0]), [[1.0, 2.0], [3.0]]]
)
def test_non_numbers_raise_dtype_error(value):
    with pytest.raises(DTypeError, match="axis_angle "):
        rot.axis_angle_to_matrix(value)
    # Beside a tensor too: the other argument is checked before it joins torch.
    with pytest.raises(DTypeError, match="translation "):
        rot.compose_pose(torch.eye(3), value)


def test_fit_rigid_recovers_a_rigid_motion_and_never_reflects():
    rng = np.random.default_rng(7)
    points = rng.normal(size=(20, 3))
    truth = Rotation.random(random_state=3).as_matrix()
    shift = np.array([0.3, -0.2, 0.1])
    rotation, translation = rot.fit_rigid(points, points @ truth.T + shift)
    np.testing.assert_allclose(rotation, truth, atol=1e-12)
    np.testing.assert_allclose(translation, shift, atol=1e-12)
    mirrored = points * np.array([1.0, 1.0, -1.0])  # the best fit is a reflection: refused
    rotation, _ = rot.fit_rigid(points, mirrored)
    assert np.linalg.det(rotation) > 0
