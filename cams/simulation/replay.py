"""Replaying a motion in MuJoCo: does the object really follow the hand?

Pen / Mov / Art are kinematic proxies; here the hand is played back in a physics simulator
(MuJoCo, Todorov et al. 2012) and the object is left free to move under gravity, contact and
friction, as GraspTTA's simulation displacement and ArtiGrasp's success rate do.

**The scene** (:func:`build_scene`): a table plane at z = 0; the object's parts as bodies, the
root free (6 DoF: resting on the table when the task does not move it, carried when it does),
each revolute joint a hinge with the joint's limits and :data:`SimSettings.damping`; every
part's collision shape the near-convex pieces of its mesh (:mod:`cams.simulation.decompose`, so
a scissors ring or a bucket stays hollow), its mass from those pieces' volume at
:data:`SimSettings.density`; friction :data:`cams.constants.FRICTION`, as Mov assumes. The
hand is 16 bodies, one per segment (palm and 15 phalanges), each the convex hull of the
vertices its bone moves most, taken at the grasp frame; they do not collide with each other or
with the table.

**The drive**: the hand is kinematic. At every simulation step each segment is put where the
motion has it (positions interpolated linearly between frames, rotations along the geodesic)
with the matching velocity, so contacts see the hand's real motion (friction carries); the
segments are heavy (:data:`SimSettings.hand_density`), so the object cannot push them aside
within a step. The object starts in its frame-0 state, settles for
:data:`SimSettings.settle_seconds` with the hand at its first pose, then the motion plays.

**The measures** (:class:`SimResult`): at each stage's end, the task joints' error (radians)
and the root's position and rotation error against the motion's object trajectory; the largest
joint error over the whole motion; how far any part moved during the approach (before the
hand is meant to touch it). A sequence succeeds when every stage's end is within the
tolerances: each joint within :data:`SimSettings.joint_tolerance` of the task's range, the root
within :data:`SimSettings.position_tolerance` and :data:`SimSettings.rotation_tolerance`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from cams.constants import CONTACT_DISTANCE, FRICTION, GRAVITY, MOTION_FPS
from cams.errors import InvalidInputError
from cams.motion import Motion
from cams.objects.model import ArticulatedObject, Joint
from cams.simulation.decompose import convex_pieces
from cams.simulation.extra import require

#: The MJCF name of the object's free root joint.
_ROOT_JOINT = "object_root"
#: The smallest joint tolerance (radians): a joint the task barely moves (or one with no
#: range) is not failed by a soft joint limit's give.
_MIN_JOINT_TOLERANCE = 0.02

__all__ = [
    "DrivenBodies",
    "SimResult",
    "SimSettings",
    "build_scene",
    "hand_bodies",
    "simulate",
    "simulate_motion",
]


@dataclass(frozen=True)
class SimSettings:
    """The simulation's physical constants and the success tolerances.

    Attributes:
        substeps: simulation steps per motion frame (at 30 fps: a 2.1 ms step).
        density: the object's density, kg/m^3, over its convex pieces' volume (a plastic or
            thin-walled object: a procedural kettle then weighs about 1 kg).
        hand_density: the driven hand segments' density, kg/m^3: heavy, so that contact cannot
            push them off their path within a step.
        damping: each object joint's damping, N m s/rad (barely braked).
        hinge_hold: each hinge's dry friction, as a multiple of the largest torque gravity
            puts on the parts it carries: above 1 a part stays where the hand leaves it, as a
            laptop's hinge holds its lid (0: free hinges).
        friction: the sliding friction coefficient of every contact (Mov's).
        settle_seconds: the object settles on the table this long before the motion plays.
        skin: the hand's soft skin, metres: a segment this close to a surface already presses
            on it (the contact margin of the hand's shapes; the scorer's contact distance, so
            the hand the scorer sees touching presses in the simulation too).
        skin_time_constant: the time constant (seconds, critically damped) in which a hand
            contact undoes a penetration: MuJoCo's stiffest advised at this step (about twice
            the step). Its soft-contact force grows with penetration as ``m / tau^2`` per
            metre, so a pad pressed ``r`` deep holds by friction when ``2 mu r / tau^2 > g``:
            from 0.35 mm at 5 ms (at MuJoCo's default 20 ms: 5.6 mm, deeper than any grasp).
        joint_tolerance: a joint succeeds within this share of the task's range (the range
            the motion moves it through; the joint's limits when it does not move), and never
            less than 0.02 rad.
        position_tolerance: the root succeeds within this distance, metres.
        rotation_tolerance: the root succeeds within this angle, degrees.
        fps: the motion's frame rate.
    """

    substeps: int = 16
    density: float = 500.0
    hand_density: float = 1.0e5
    damping: float = 0.02
    hinge_hold: float = 1.2
    friction: float = FRICTION
    settle_seconds: float = 0.2
    skin: float = CONTACT_DISTANCE
    skin_time_constant: float = 0.005
    joint_tolerance: float = 0.10
    position_tolerance: float = 0.02
    rotation_tolerance: float = 15.0
    fps: float = MOTION_FPS

    def __post_init__(self) -> None:
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int):
            raise InvalidInputError(f"substeps must be a whole number, got {self.substeps!r}")
        if self.substeps < 1:
            raise InvalidInputError(f"substeps must be at least 1, got {self.substeps}")
        for name in (
            "density",
            "hand_density",
            "fps",
            "position_tolerance",
            "skin_time_constant",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InvalidInputError(f"{name} must be a positive number, got {value!r}")
        for name in (
            "damping",
            "hinge_hold",
            "friction",
            "settle_seconds",
            "skin",
            "joint_tolerance",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidInputError(f"{name} must be a number >= 0, got {value!r}")
        if not 0 < self.rotation_tolerance <= 180:
            raise InvalidInputError(
                f"rotation_tolerance must lie in (0, 180] degrees, got {self.rotation_tolerance!r}"
            )


@dataclass(frozen=True)
class SimResult:
    """What happened to the object when the motion was replayed.

    Attributes:
        success: every stage's end within the tolerances (:class:`SimSettings`).
        stage_ends: the frames checked (each stage's last frame).
        joint_errors: per stage end, the largest task-joint error, radians (empty for a rigid
            object).
        max_joint_error: the largest task-joint error over every frame, radians (None for a
            rigid object).
        root_position_errors: per stage end, the root's position error, metres.
        root_rotation_errors: per stage end, the root's rotation error, degrees.
        approach_displacement: the farthest any part's origin moved from where the motion has
            it during the approach stage (frames before the first stage's end), metres.
        part_poses: (T, P, 4, 4) the simulated parts' poses per frame.
        joint_values: (T, J) the simulated task joints' values per frame.
    """

    success: bool
    stage_ends: tuple[int, ...]
    joint_errors: tuple[float, ...]
    max_joint_error: float | None
    root_position_errors: tuple[float, ...]
    root_rotation_errors: tuple[float, ...]
    approach_displacement: float
    part_poses: np.ndarray
    joint_values: np.ndarray

    def to_json(self) -> dict[str, Any]:
        """The measures, without the trajectories."""
        return {
            "success": self.success,
            "stage_ends": list(self.stage_ends),
            "joint_errors": list(self.joint_errors),
            "max_joint_error": self.max_joint_error,
            "root_position_errors": list(self.root_position_errors),
            "root_rotation_errors": list(self.root_rotation_errors),
            "approach_displacement": self.approach_displacement,
        }


def _numbers(values: np.ndarray) -> str:
    return " ".join(f"{v:.7g}" for v in np.asarray(values, dtype=np.float64).ravel())


def _quat(rotation: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) of (..., 3, 3) rotation matrices."""
    from cams.rotations import matrix_to_axis_angle

    axis_angle = matrix_to_axis_angle(rotation)
    angle = np.linalg.norm(axis_angle, axis=-1, keepdims=True)
    axis = np.divide(axis_angle, angle, out=np.zeros_like(axis_angle), where=angle > 1e-12)
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def _joint_name(obj: ArticulatedObject, name: str) -> str:
    """The MJCF name of ``obj``'s joint ``name``: by index, since a part's or joint's own name
    may hold any character, and MJCF is XML (bodies likewise: ``part3``)."""
    return f"joint{[j.name for j in obj.joints].index(name)}"


def _pose_attributes(pose: np.ndarray) -> str:
    return f'pos="{_numbers(pose[:3, 3])}" quat="{_numbers(_quat(pose[:3, :3]))}"'


@dataclass(frozen=True)
class DrivenBodies:
    """Kinematically driven collision shapes: a hand's segments, or a test's fingertips.

    Attributes:
        hulls: K convex shapes, each its (N, 3) corners in its body's own frame.
        poses: (T, K, 4, 4) each body's world pose per motion frame.

    They press on a surface within :attr:`SimSettings.skin` of it.
    """

    hulls: tuple[np.ndarray, ...]
    poses: np.ndarray


def hand_bodies(motion: Motion, mano_dir: str | os.PathLike[str] | None = None) -> DrivenBodies:
    """The motion's hand as 16 driven segments (palm and phalanges): each the hull of the
    vertices its bone moves most, in the bone's frame at the grasp frame (the end of the first
    stage), where the hand's shape matters most."""
    import torch

    from cams.hand import create_hand_model
    from cams.motion import hand_segment_poses

    transforms, vertices = hand_segment_poses(motion, mano_dir)
    hand = create_hand_model(motion.hand.model, motion.hand.side, mano_dir, dtype=torch.float64)
    segment = hand.vertex_segment.numpy()
    grasp = int(motion.stage_boundaries[1]) if len(motion.stage_boundaries) > 1 else 0
    hulls, kept = [], []
    for k in range(transforms.shape[1]):
        mine = vertices[grasp, segment == k]
        if len(mine) < 4:
            continue
        pose = transforms[grasp, k]
        hulls.append((mine - pose[:3, 3]) @ pose[:3, :3])
        kept.append(k)
    return DrivenBodies(tuple(hulls), transforms[:, kept])


def build_scene(
    obj: ArticulatedObject,
    start_pose: np.ndarray,
    driven: DrivenBodies,
    settings: SimSettings,
    cache: bool = True,
) -> str:
    """The MJCF document of the scene (module docstring): ``obj`` with its root at
    ``start_pose`` (4, 4) and its joints at 0, and the driven bodies.

    Raises:
        InvalidMeshError: a part cannot be decomposed (flat or degenerate).
    """
    assets: list[str] = []
    friction = f'friction="{settings.friction:.6g} 0.005 0.0001"'
    # Contact filter: object pieces (type 1) touch the driven bodies (2) and the table (4);
    # driven bodies touch only the object; parts of one object do not touch each other.
    piece = f'contype="1" conaffinity="6" condim="3" {friction} density="{settings.density:.6g}"'
    bodies: dict[str, list[str]] = {}
    for k, part in enumerate(obj.parts):
        pieces = convex_pieces(part.vertices, part.faces, f"part {part.name!r}", cache)
        geoms = []
        for i, corners in enumerate(pieces):
            assets.append(f'<mesh name="part{k}_{i}" vertex="{_numbers(corners)}"/>')
            geoms.append(f'<geom type="mesh" mesh="part{k}_{i}" {piece}/>')
        bodies[part.name] = geoms
    children: dict[str, list[Joint]] = {}
    for joint in obj.joints:
        children.setdefault(joint.parent, []).append(joint)

    names = obj.part_names

    def body(name: str, pose: np.ndarray, joint: Joint | None) -> str:
        inner = list(bodies[name])
        if joint is None:
            inner.insert(0, f'<freejoint name="{_ROOT_JOINT}"/>')
        elif joint.kind == "revolute":
            inner.insert(
                0,
                f'<joint name="{_joint_name(obj, joint.name)}" type="hinge" '
                f'axis="{_numbers(joint.axis)}" '
                f'range="{joint.lower:.9g} {joint.upper:.9g}" limited="true" '
                f'damping="{settings.damping:.6g}"/>',
            )
        for child in children.get(name, []):
            inner.append(body(child.child, child.origin, child))
        return (
            f'<body name="part{names.index(name)}" {_pose_attributes(pose)}>{"".join(inner)}</body>'
        )

    object_xml = body(obj.parts[0].name, start_pose, None)
    driven_xml = []
    shape = (
        f'contype="2" conaffinity="0" condim="3" {friction} '
        f'density="{settings.hand_density:.6g}" margin="{settings.skin:.6g}" '
        # The skin's contact time constant, which outweighs the object's default softness in
        # the pair's average.
        f'solref="{settings.skin_time_constant:.6g} 1" solmix="1000"'
    )
    for k, hull in enumerate(driven.hulls):
        assets.append(f'<mesh name="driven{k}" vertex="{_numbers(hull)}"/>')
        driven_xml.append(
            f'<body name="driven{k}" gravcomp="1"><freejoint/>'
            f'<geom type="mesh" mesh="driven{k}" {shape}/></body>'
        )
    timestep = 1.0 / (settings.fps * settings.substeps)
    return (
        '<mujoco model="cams-replay">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{timestep:.9g}" gravity="0 0 {-GRAVITY:.6g}" cone="elliptic" '
        'impratio="10" integrator="implicitfast"/>'
        f"<asset>{''.join(assets)}</asset>"
        "<worldbody>"
        f'<geom name="table" type="plane" size="0 0 1" contype="4" conaffinity="0" {friction}/>'
        f"{object_xml}{''.join(driven_xml)}"
        "</worldbody></mujoco>"
    )


def simulate_motion(
    motion: Motion,
    settings: SimSettings | None = None,
    mano_dir: str | os.PathLike[str] | None = None,
    cache: bool = True,
) -> SimResult:
    """Replay ``motion``'s hand with MuJoCo and measure how the object followed (module
    docstring).

    Raises:
        SimulationUnavailableError: ``mujoco`` or ``coacd`` is not installed.
        InvalidMeshError: a part cannot be decomposed into convex pieces.
        MotionFileError: the motion's hand does not fit its hand model.
    """
    settings = settings or SimSettings()
    return simulate(
        motion.object,
        motion.part_poses,
        motion.joint_values,
        motion.joint_names,
        motion.stage_boundaries,
        hand_bodies(motion, mano_dir),
        settings,
        cache,
    )


def simulate(
    obj: ArticulatedObject,
    part_poses: np.ndarray,
    joint_values: np.ndarray,
    joint_names: tuple[str, ...] | list[str],
    stage_boundaries: np.ndarray,
    driven: DrivenBodies,
    settings: SimSettings | None = None,
    cache: bool = True,
) -> SimResult:
    """Replay ``driven`` against ``obj`` and compare the object's simulated motion with the
    intended one (``part_poses`` (T, P, 4, 4), ``joint_values`` (T, J) of ``joint_names``,
    stages ending at ``stage_boundaries[1:]``).

    Raises:
        SimulationUnavailableError: ``mujoco`` or ``coacd`` is not installed.
        InvalidMeshError: a part cannot be decomposed into convex pieces.
        InvalidInputError: the arrays do not fit together.
    """
    from cams.rotations import axis_angle_to_matrix

    settings = settings or SimSettings()
    frames = int(part_poses.shape[0])
    if driven.poses.shape[:2] != (frames, len(driven.hulls)) or joint_values.shape[0] != frames:
        raise InvalidInputError(
            f"the driven bodies' poses {driven.poses.shape[:2]}, the joint values "
            f"{joint_values.shape} and the parts' poses ({frames} frames) do not fit together"
        )
    mujoco = require("mujoco")
    model = mujoco.MjModel.from_xml_string(
        build_scene(obj, part_poses[0, 0], driven, settings, cache)
    )
    data = mujoco.MjData(model)

    def address(kind: Any, name: str) -> int:
        return int(mujoco.mj_name2id(model, kind, name))

    hinges = [
        address(mujoco.mjtObj.mjOBJ_JOINT, _joint_name(obj, j.name)) for j in obj.revolute_joints
    ]
    _hold_hinges(mujoco, model, data, hinges, settings.hinge_hold)

    part_ids = [address(mujoco.mjtObj.mjOBJ_BODY, f"part{k}") for k in range(len(obj.parts))]
    joints = [
        int(model.jnt_qposadr[address(mujoco.mjtObj.mjOBJ_JOINT, _joint_name(obj, name))])
        for name in joint_names
    ]
    free = [
        model.body_jntadr[address(mujoco.mjtObj.mjOBJ_BODY, f"driven{k}")]
        for k in range(len(driven.hulls))
    ]
    qpos = [int(model.jnt_qposadr[j]) for j in free]
    qvel = [int(model.jnt_dofadr[j]) for j in free]
    positions, linear, rotations, angular = _drive_plan(driven.poses, settings.fps)

    def drive(frame: int, weight: float, still: bool = False) -> None:
        if frames < 2 or still:
            position, rotation = positions[frame], rotations[frame]
            velocity = spin = np.zeros_like(positions[frame])
        else:
            position = positions[frame] + weight * linear[frame] / settings.fps
            rotation = rotations[frame] @ axis_angle_to_matrix(
                weight * angular[frame] / settings.fps
            )
            velocity, spin = linear[frame], angular[frame]
        quats = _quat(rotation)
        for k in range(len(qpos)):
            data.qpos[qpos[k] : qpos[k] + 3] = position[k]
            data.qpos[qpos[k] + 3 : qpos[k] + 7] = quats[k]
            data.qvel[qvel[k] : qvel[k] + 3] = velocity[k]
            data.qvel[qvel[k] + 3 : qvel[k] + 6] = spin[k]  # a free joint's spin: body frame

    # The root starts where the MJCF puts it (frame 0's pose); the joints at frame 0's values.
    for adr, value in zip(joints, joint_values[0], strict=True):
        data.qpos[adr] = value
    for _ in range(round(settings.settle_seconds * settings.fps * settings.substeps)):
        drive(0, 0.0, still=True)
        mujoco.mj_step(model, data)

    poses = np.zeros((frames, len(obj.parts), 4, 4))
    values = np.zeros((frames, len(joints)))

    def record(frame: int) -> None:
        mujoco.mj_kinematics(model, data)
        poses[frame, :, :3, :3] = data.xmat[part_ids].reshape(-1, 3, 3)
        poses[frame, :, :3, 3] = data.xpos[part_ids]
        poses[frame, :, 3, 3] = 1.0
        values[frame] = data.qpos[joints]

    drive(0, 0.0)
    record(0)
    for frame in range(frames - 1):
        for sub in range(settings.substeps):
            drive(frame, sub / settings.substeps)
            mujoco.mj_step(model, data)
        record(frame + 1)
    return _measure(
        obj, part_poses, joint_values, joint_names, stage_boundaries, settings, poses, values
    )


def _hold_hinges(mujoco: Any, model: Any, data: Any, joints: list[int], hold: float) -> None:
    """Give each hinge a friction torque ``hold`` times the largest torque gravity can put on
    the parts it carries (their weight times their centre of mass's distance from the axis,
    times the sine of the axis's angle from the vertical: nothing about a vertical pivot), so
    that a lid left open stays open, as a laptop's hinge holds it."""
    mujoco.mj_forward(model, data)
    for joint in joints:
        body = int(model.jnt_bodyid[joint])
        axis = data.xaxis[joint]
        offset = data.subtree_com[body] - data.xanchor[joint]
        lever = float(np.linalg.norm(offset - (offset @ axis) * axis))
        weight = float(model.body_subtreemass[body]) * GRAVITY
        tilt = float(np.linalg.norm(np.cross(axis, [0.0, 0.0, 1.0])))
        model.dof_frictionloss[model.jnt_dofadr[joint]] = hold * weight * lever * tilt


def _drive_plan(poses: np.ndarray, fps: float) -> tuple[np.ndarray, ...]:
    """Per frame: the bodies' positions, linear velocities (world) to the next frame, rotations
    and angular velocities (body frame) to the next frame."""
    from cams.rotations import matrix_to_axis_angle

    rotations, positions = poses[..., :3, :3], poses[..., :3, 3]
    linear = np.diff(positions, axis=0) * fps
    relative = np.swapaxes(rotations[:-1], -1, -2) @ rotations[1:]
    angular = matrix_to_axis_angle(relative) * fps
    return positions, linear, rotations, angular


def _measure(
    obj: ArticulatedObject,
    planned: np.ndarray,
    intended: np.ndarray,
    joint_names: tuple[str, ...] | list[str],
    stage_boundaries: np.ndarray,
    settings: SimSettings,
    poses: np.ndarray,
    values: np.ndarray,
) -> SimResult:
    from cams.rotations import angular_displacement

    ends = tuple(int(b) for b in np.asarray(stage_boundaries)[1:])
    if intended.shape[1]:
        span = np.ptp(intended, axis=0)
        limits = np.array([obj.joint(n).upper - obj.joint(n).lower for n in joint_names])
        span = np.where(span > 1e-6, span, limits)
        tolerance = np.maximum(settings.joint_tolerance * span, _MIN_JOINT_TOLERANCE)
        errors = np.abs(values - intended)
        joint_errors: tuple[float, ...] = tuple(float(errors[e].max()) for e in ends)
        max_joint: float | None = float(errors.max())
        joints_ok = all(bool(np.all(errors[e] <= tolerance)) for e in ends)
    else:  # a rigid object: no joint to err
        joint_errors, max_joint, joints_ok = (), None, True
    root, wanted = poses[:, 0], planned[:, 0]
    position = np.linalg.norm(root[:, :3, 3] - wanted[:, :3, 3], axis=-1)
    turned = angular_displacement(wanted[:, :3, :3], root[:, :3, :3])
    rotation = np.degrees(np.linalg.norm(turned, axis=-1))
    approach = ends[0] if ends else 0
    moved = np.linalg.norm(poses[:approach, :, :3, 3] - planned[:approach, :, :3, 3], axis=-1)
    success = joints_ok and all(
        position[e] <= settings.position_tolerance and rotation[e] <= settings.rotation_tolerance
        for e in ends
    )
    return SimResult(
        success=bool(success),
        stage_ends=ends,
        joint_errors=joint_errors,
        max_joint_error=max_joint,
        root_position_errors=tuple(float(position[e]) for e in ends),
        root_rotation_errors=tuple(float(rotation[e]) for e in ends),
        approach_displacement=float(moved.max(initial=0.0)),
        part_poses=poses,
        joint_values=values,
    )
