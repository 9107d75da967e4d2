"""Grasp modes: the ways a person does each category's task, as data (cams/data/grasp_modes/).

A grasp mode says which finger touches which part where: one contact template per finger
that touches, at a position in that part's normalised space (NPCS, the per-axis min-max box of
:class:`cams.objects.Normalization`, so one template fits every instance of the category) with
the outward surface normal expected there (in the part's frame), and a region radius (metres)
within which the contact is jittered from one sequence to the next. It also gives a rough palm
orientation in the frame of its anchor part (the part the wrist rides with), and a curl preset
(0 straight .. 1 fully flexed, per finger) for the fingers that touch nothing. A mode that holds
both parts of the task's joint (scissors rings, pliers handles) may say how far the wrist turns
with the other part (``ride``: 0 rides with the anchor alone, 0.5 half-way between the two, as a
hand opening scissors turns by about half the blades' angle).

A mode file (one per category)::

    {"format": "cams-grasp-modes", "version": 1, "category": "laptop",
     "modes": [{"name": "...", "description": "...", "taxonomy": "...", "anchor": "lid",
                "ride": 0.0,
                "palm": {"normal": [x, y, z], "fingers": [x, y, z]},
                "curl": {"thumb": 0.2, "index": 0.3, "middle": 0.35, "ring": 0.45, "little": 0.55},
                "contacts": [{"finger": "thumb", "part": "lid", "position": [u, v, w],
                              "normal": [x, y, z], "region": 0.006, "side": "pad"}, ...]},
               ...]}

``palm.normal`` is the direction the palm faces, ``palm.fingers`` the direction the straight
fingers point (at right angles to it); both are unit-free directions in the anchor part's frame.
A contact's ``side`` is "pad" (the default: the finger's palmar side presses) or "back" (its
dorsal side does, as a finger in a scissors ring pushing it open).

Instantiating a mode on an instance (:func:`instantiate`) maps each template to the part's
metric frame, jitters it within its region (in the plane the normal spans), and matches it onto
the real surface with the engine's position-plus-normal projection
(:meth:`cams.geometry.Mesh.project_contact`): the contact targets are surface points with the
surface's own normals.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from cams.constants import (
    CONTACT_NORMAL_ANGLE,
    GRASP_JITTER_DRAWS,
    GRASP_MAX_REGION,
    GRASP_PALM_ORTHOGONALITY,
    GRASP_TEMPLATE_MAX_OFFSET,
    REACH_PALM_CENTRE,
)
from cams.errors import InvalidInputError, ModelFileError
from cams.objects.model import CATEGORIES, ArticulatedObject

__all__ = [
    "GRASP_MODES_FORMAT",
    "GRASP_MODES_VERSION",
    "ContactTargets",
    "ContactTemplate",
    "GraspMode",
    "ReachFrame",
    "category_part_names",
    "instantiate",
    "load_grasp_modes",
    "parse_grasp_modes",
    "reach_frame",
    "read_grasp_mode_file",
]

GRASP_MODES_FORMAT = "cams-grasp-modes"
GRASP_MODES_VERSION = 1

_TOP_KEYS = {"format", "version", "category", "modes"}
_MODE_KEYS = {"name", "description", "taxonomy", "anchor", "ride", "palm", "curl", "contacts"}
_CONTACT_KEYS = {"finger", "part", "position", "normal", "region", "side"}
#: Which side of the finger touches: its pad (palmar side) or its back (dorsal side, e.g. a
#: finger in a scissors ring pushing it open).
SIDES = ("pad", "back")


@dataclass(frozen=True)
class ContactTemplate:
    """Where one finger touches one part.

    Attributes:
        finger: one of :data:`cams.hand.FINGERS` (thumb, index, middle, ring, little).
        part: the part's name.
        position: (3,) in the part's normalised space, each coordinate in [0, 1].
        normal: (3,) unit outward surface normal expected there, part frame.
        region: jitter radius, metres.
        side: "pad" (the finger's palmar side touches) or "back" (its dorsal side does).
    """

    finger: str
    part: str
    position: np.ndarray
    normal: np.ndarray
    region: float
    side: str = "pad"


@dataclass(frozen=True)
class GraspMode:
    """One way to do a category's task (see the module docstring).

    Attributes:
        category: the object category.
        name: the mode's name, unique within its category.
        description: one sentence, for people.
        taxonomy: the GRASP taxonomy's name for it (Feix et al. 2016).
        anchor: the part the wrist rides with; ``palm_normal`` and ``palm_fingers`` are in its
            frame.
        ride: share (0 .. 1) of the task joint's turn, from the anchor toward the joint's other
            part, that the wrist turns with (0: with the anchor alone).
        palm_normal: (3,) unit direction the palm faces.
        palm_fingers: (3,) unit direction the straight fingers point, at right angles to it.
        curl: (5,) flexion preset per finger (:data:`FINGERS` order), 0 straight .. 1 fully
            flexed within the anatomical limits.
        contacts: the templates, at most one per finger.
    """

    category: str
    name: str
    description: str
    taxonomy: str
    anchor: str
    palm_normal: np.ndarray
    palm_fingers: np.ndarray
    curl: np.ndarray
    contacts: tuple[ContactTemplate, ...]
    ride: float = 0.0

    @property
    def fingers(self) -> tuple[str, ...]:
        """The fingers that touch, in the templates' order."""
        return tuple(c.finger for c in self.contacts)


@dataclass(frozen=True)
class ContactTargets:
    """A mode's templates matched onto one instance: one row per contact.

    Attributes:
        fingers: (N,) the finger of each contact.
        parts: (N,) index of each contact's part in the object's ``parts``.
        points: (N, 3) surface points, each in its part's frame, metres.
        normals: (N, 3) unit outward surface normals there, part frames.
        offsets: (N,) metres from each (jittered) template position to its matched point.
        facing: (N, 3) the templates' own unit normals, part frames: the direction the pad
            presses from (on a sharp edge it lies between the faces that meet there).
        sides: (N,) which side of each finger touches ("pad" or "back").
    """

    fingers: tuple[str, ...]
    parts: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    facing: np.ndarray
    sides: tuple[str, ...]

    def world(self, part_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) and normals (N, 3) with the parts at ``part_poses`` (P, 4, 4)."""
        rotations, points = self._rotations(part_poses)
        return points, np.einsum("nij,nj->ni", rotations, self.normals)

    def world_facing(self, part_poses: np.ndarray) -> np.ndarray:
        """(N, 3) the templates' normals in the world with the parts at ``part_poses``."""
        rotations, _ = self._rotations(part_poses)
        facing: np.ndarray = np.einsum("nij,nj->ni", rotations, self.facing)
        return facing

    def _rotations(self, part_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        poses = np.asarray(part_poses)[self.parts]
        points = np.einsum("nij,nj->ni", poses[:, :3, :3], self.points) + poses[:, :3, 3]
        return poses[:, :3, :3], points


@functools.cache
def category_part_names(category: str) -> tuple[str, ...]:
    """The part names of ``category``'s procedural instances (the same for every seed)."""
    from cams.objects.generators import generate

    if category not in CATEGORIES:
        raise InvalidInputError(f"unknown category {category!r}; CAMS knows {sorted(CATEGORIES)}")
    return tuple(generate(category, 0).part_names)


def _fail(where: str, message: str) -> ModelFileError:
    return ModelFileError(f"{where}: {message}")


def _vector(value: Any, where: str, what: str) -> np.ndarray:
    """Three finite numbers."""
    ok = isinstance(value, list) and len(value) == 3
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    array = np.array(value, dtype=np.float64) if ok else np.zeros(0)
    if not ok or not np.isfinite(array).all():
        raise _fail(where, f"{what} must be a list of 3 finite numbers, got {value!r:.60}")
    return array


def _direction(value: Any, where: str, what: str) -> np.ndarray:
    """Three finite numbers of non-zero length, made unit."""
    vector = _vector(value, where, what)
    length = float(np.linalg.norm(vector))
    if length < 1e-9:
        raise _fail(where, f"{what} must be a direction, not the zero vector")
    return vector / length


def _unknown(data: dict[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(data) - allowed)
    if extra:
        raise _fail(where, f"unknown key {extra[0]!r} (allowed: {sorted(allowed)})")


def _text(data: dict[str, Any], key: str, where: str, required: bool = True) -> str:
    value = data.get(key, None if required else "")
    if not isinstance(value, str) or (required and not value):
        raise _fail(where, f"{key} must be a non-empty string, got {value!r:.60}")
    return value


def _contact(raw: Any, where: str, parts: tuple[str, ...]) -> ContactTemplate:
    if not isinstance(raw, dict):
        raise _fail(where, "a contact must be an object with finger, part, position, normal")
    from cams.hand.model import FINGERS  # the hand's names; imports torch, so only here

    _unknown(raw, _CONTACT_KEYS, where)
    finger = raw.get("finger")
    if finger not in FINGERS:
        raise _fail(where, f"finger {finger!r:.40} does not exist; the fingers are {list(FINGERS)}")
    part = raw.get("part")
    if part not in parts:
        raise _fail(where, f"part {part!r:.40} does not exist; this category has {list(parts)}")
    position = _vector(raw.get("position"), where, "position")
    if not ((position >= 0.0).all() and (position <= 1.0).all()):
        raise _fail(
            where,
            f"position {position.tolist()} lies outside [0, 1]^3 (the part's normalised space)",
        )
    normal = _direction(raw.get("normal"), where, "normal")
    region = raw.get("region", 0.0)
    ok = isinstance(region, int | float) and not isinstance(region, bool)
    if not ok or not 0.0 <= region <= GRASP_MAX_REGION:
        raise _fail(
            where,
            f"region must be a number of metres in [0, {GRASP_MAX_REGION}], got {region!r:.40}",
        )
    side = raw.get("side", "pad")
    if side not in SIDES:
        raise _fail(where, f"side must be one of {list(SIDES)}, got {side!r:.40}")
    for array in (position, normal):
        array.setflags(write=False)
    return ContactTemplate(str(finger), str(part), position, normal, float(region), str(side))


def _curl(raw: Any, where: str) -> np.ndarray:
    from cams.hand.model import FINGERS

    if not isinstance(raw, dict) or set(raw) != set(FINGERS):
        raise _fail(where, f"curl must give a number in [0, 1] for each of {list(FINGERS)}")
    values = []
    for finger in FINGERS:
        value = raw[finger]
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not 0.0 <= value <= 1.0:
            raise _fail(where, f"curl of {finger} must be a number in [0, 1], got {value!r:.40}")
        values.append(float(value))
    array = np.array(values)
    array.setflags(write=False)
    return array


def _mode(raw: Any, where: str, category: str, parts: tuple[str, ...]) -> GraspMode:
    if not isinstance(raw, dict):
        raise _fail(where, "a mode must be a JSON object")
    name = _text(raw, "name", where)
    where = f"{where} ({name!r})"
    _unknown(raw, _MODE_KEYS, where)
    anchor = raw.get("anchor")
    if anchor not in parts:
        raise _fail(
            where, f"anchor part {anchor!r:.40} does not exist; this category has {list(parts)}"
        )
    ride = raw.get("ride", 0.0)
    if isinstance(ride, bool) or not isinstance(ride, int | float) or not 0.0 <= ride <= 1.0:
        raise _fail(where, f"ride must be a number in [0, 1], got {ride!r:.40}")
    palm = raw.get("palm")
    if not isinstance(palm, dict) or set(palm) != {"normal", "fingers"}:
        raise _fail(where, "palm must be an object with 'normal' and 'fingers' directions")
    palm_normal = _direction(palm["normal"], where, "palm normal")
    palm_fingers = _direction(palm["fingers"], where, "palm fingers")
    if abs(float(palm_normal @ palm_fingers)) > GRASP_PALM_ORTHOGONALITY:
        raise _fail(where, "the palm's normal and finger directions must be at right angles")
    contacts_raw = raw.get("contacts")
    if not isinstance(contacts_raw, list) or not contacts_raw:
        raise _fail(where, "contacts must be a non-empty list")
    contacts = tuple(_contact(c, f"{where} contact {k}", parts) for k, c in enumerate(contacts_raw))
    fingers = [c.finger for c in contacts]
    if len(set(fingers)) != len(fingers):
        raise _fail(where, "each finger may have at most one contact")
    for array in (palm_normal, palm_fingers):
        array.setflags(write=False)
    return GraspMode(
        category=category,
        name=name,
        description=_text(raw, "description", where),
        taxonomy=_text(raw, "taxonomy", where, required=False),
        anchor=str(anchor),
        palm_normal=palm_normal,
        palm_fingers=palm_fingers,
        curl=_curl(raw.get("curl"), where),
        contacts=contacts,
        ride=float(ride),
    )


def parse_grasp_modes(
    document: Any, where: str, category: str | None = None
) -> tuple[GraspMode, ...]:
    """Check a grasp-mode document (parsed JSON) and build its modes.

    Args:
        document: the parsed file.
        where: names the file in messages.
        category: the category the file must be for; any known one when None.

    Raises:
        ModelFileError: the first problem, one sentence naming the file, the mode and the
            contact: a wrong format or version, an unknown category, a finger or part that
            does not exist, a position outside [0, 1]^3, a zero or non-numeric normal...
    """
    if not isinstance(document, dict):
        raise _fail(where, "a grasp-mode file must hold a JSON object")
    _unknown(document, _TOP_KEYS, where)
    if document.get("format") != GRASP_MODES_FORMAT:
        raise _fail(
            where, f"format must be {GRASP_MODES_FORMAT!r}, got {document.get('format')!r:.40}"
        )
    version = document.get("version")
    if version != GRASP_MODES_VERSION or isinstance(version, bool):
        raise _fail(
            where, f"version {version!r:.20} is not supported (CAMS reads {GRASP_MODES_VERSION})"
        )
    found = document.get("category")
    if found not in CATEGORIES:
        raise _fail(where, f"unknown category {found!r:.40}; CAMS knows {sorted(CATEGORIES)}")
    if category is not None and found != category:
        raise _fail(where, f"the modes are for {found}, not for {category}")
    parts = category_part_names(str(found))
    raw_modes = document.get("modes")
    if not isinstance(raw_modes, list) or not raw_modes:
        raise _fail(where, "modes must be a non-empty list")
    modes = tuple(_mode(m, f"{where} mode {k}", str(found), parts) for k, m in enumerate(raw_modes))
    names = [m.name for m in modes]
    if len(set(names)) != len(names):
        raise _fail(where, "mode names must be unique")
    return modes


def read_grasp_mode_file(path: str | Path, category: str | None = None) -> tuple[GraspMode, ...]:
    """The modes of a grasp-mode JSON file (see :func:`parse_grasp_modes`).

    Raises:
        FileNotFoundError: no such file.
        ModelFileError: unreadable, not JSON, or not a valid grasp-mode document.
    """
    where = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError) as err:
        raise ModelFileError(f"{where}: cannot be read ({err})") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as err:
        raise ModelFileError(f"{where}: not valid JSON ({err.msg}, line {err.lineno})") from None
    return parse_grasp_modes(document, where, category)


def _builtin_document(category: str) -> tuple[str, str]:
    path = resources.files("cams") / "data" / "grasp_modes" / f"{category}.json"
    return f"grasp_modes/{category}.json", path.read_text(encoding="utf-8")


@functools.cache
def _builtin_modes(category: str) -> tuple[GraspMode, ...]:
    where, text = _builtin_document(category)
    return parse_grasp_modes(json.loads(text), where, category)


def load_grasp_modes(category: str, folder: str | Path | None = None) -> tuple[GraspMode, ...]:
    """The grasp modes of ``category``: the built-in ones, or ``folder/CATEGORY.json``.

    Raises:
        InvalidInputError: an unknown category.
        FileNotFoundError, ModelFileError: see :func:`read_grasp_mode_file`.
    """
    if category not in CATEGORIES:
        raise InvalidInputError(f"unknown category {category!r}; CAMS knows {sorted(CATEGORIES)}")
    if folder is None:
        return _builtin_modes(category)
    return read_grasp_mode_file(Path(folder) / f"{category}.json", category)


def _tangent_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) unit vectors at right angles to ``normal`` and to each other."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = np.cross(normal, helper)
    first /= np.linalg.norm(first)
    return np.stack([first, np.cross(normal, first)])


def instantiate(
    mode: GraspMode, obj: ArticulatedObject, rng: np.random.Generator | None = None
) -> ContactTargets:
    """Match ``mode``'s templates onto ``obj``'s surface.

    Each template goes from its part's normalised space to the part's metric frame, moves by a
    uniform draw in the disc of radius ``region`` at right angles to its normal (when ``rng``
    is given; none without), and is projected onto the surface: the nearest point among the
    faces whose normal lies within ``CONTACT_NORMAL_ANGLE`` of the template's. A draw that
    finds no such face within ``GRASP_TEMPLATE_MAX_OFFSET`` is drawn again, up to
    ``GRASP_JITTER_DRAWS`` times, and then the template's own position is taken.

    Raises:
        InvalidInputError: ``obj`` is not of the mode's category, a template finds no face
            with a fitting normal within ``GRASP_TEMPLATE_MAX_OFFSET`` (the template does not
            fit this instance), or the mode rides with a joint its anchor is not part of.
    """
    if obj.category != mode.category:
        raise InvalidInputError(
            f"grasp mode {mode.name!r} is for a {mode.category}, not a {obj.category}"
        )
    joints = obj.revolute_joints
    if mode.ride > 0 and not (joints and mode.anchor in (joints[0].parent, joints[0].child)):
        raise InvalidInputError(
            f"grasp mode {mode.name!r} rides with the task's joint, but its anchor "
            f"{mode.anchor!r} is not a part of that joint"
        )
    names = obj.part_names
    missing = sorted({c.part for c in mode.contacts} - set(names))
    if missing:
        raise InvalidInputError(
            f"grasp mode {mode.name!r} touches the parts {missing}, which this {obj.category} "
            f"does not have (its parts: {names})"
        )
    parts = np.array([names.index(c.part) for c in mode.contacts], dtype=np.int64)
    points, normals, offsets = [], [], []
    for template, k in zip(mode.contacts, parts, strict=True):
        part = obj.parts[int(k)]
        centre = part.normalization.denormalize(template.position)
        # Jittered positions first (each drawn again if it lands where no surface of the
        # template's facing is near: past a handle's bend), then the template's own.
        draws = GRASP_JITTER_DRAWS if rng is not None and template.region > 0 else 0
        for draw in range(draws + 1):
            position = centre
            if draw < draws:
                assert rng is not None
                radius = template.region * np.sqrt(rng.uniform())
                angle = rng.uniform(0.0, 2.0 * np.pi)
                position = centre + radius * (
                    np.array([np.cos(angle), np.sin(angle)]) @ _tangent_basis(template.normal)
                )
            found = part.engine_mesh().project_contact(
                position[None], template.normal[None], CONTACT_NORMAL_ANGLE
            )
            offset = float(found.distance[0])
            if found.face[0] >= 0 and offset <= GRASP_TEMPLATE_MAX_OFFSET:
                break
        else:
            raise InvalidInputError(
                f"grasp mode {mode.name!r}: the {template.finger}'s template finds no surface of "
                f"{obj.name or obj.category}'s {template.part} facing "
                f"{template.normal.round(2).tolist()} within {GRASP_TEMPLATE_MAX_OFFSET * 100:g} cm"
            )
        points.append(found.point[0])
        normals.append(found.normal[0])
        offsets.append(offset)
    return ContactTargets(
        fingers=mode.fingers,
        parts=parts,
        points=np.array(points),
        normals=np.array(normals),
        offsets=np.array(offsets),
        facing=np.array([c.normal for c in mode.contacts]),
        sides=tuple(c.side for c in mode.contacts),
    )


@dataclass(frozen=True)
class ReachFrame:
    """Where a hand reaching for an instance comes from, the same whatever mode it will use.

    Attributes:
        centre: (3,) the mean of the modes' contact centroids (unjittered), world frame.
        palm: (3,) unit mean of the modes' palm directions (world): the reach comes from its
            far side.
        fingers: (3,) unit mean of the modes' finger directions, at right angles to ``palm``.
    """

    centre: np.ndarray
    palm: np.ndarray
    fingers: np.ndarray

    def wrist(self, offset: np.ndarray) -> np.ndarray:
        """The wrist of a hand turned like this frame whose palm centre (the mean of the finger
        bases, about 9 cm from the wrist along the fingers) lies ``offset`` from ``centre``."""
        return self.centre + offset - REACH_PALM_CENTRE * self.fingers


def reach_frame(
    modes: tuple[GraspMode, ...] | list[GraspMode], obj: ArticulatedObject, part_poses: np.ndarray
) -> ReachFrame:
    """The :class:`ReachFrame` of ``obj`` with its parts at ``part_poses`` (P, 4, 4).

    A start hand placed from this frame tells nothing of the mode the hand goes on to use (a
    start placed behind the coming grasp's palm would give it away to a planner conditioned on
    the start). Modes that do not fit ``obj`` are left out; with none (or palm directions that
    cancel) the hand comes from above: palm down, fingers along +x, over the parts' origins.
    """
    up = np.array([0.0, 0.0, 1.0])
    centres, palms, fingers = [], [], []
    for mode in modes:
        try:
            targets = instantiate(mode, obj)
        except InvalidInputError:
            continue
        points, _ = targets.world(part_poses)
        anchor = part_poses[obj.part_names.index(mode.anchor), :3, :3]
        centres.append(points.mean(axis=0))
        palms.append(anchor @ mode.palm_normal)
        fingers.append(anchor @ mode.palm_fingers)
    if not centres:
        centre = part_poses[:, :3, 3].mean(axis=0)
        return ReachFrame(centre, -up, np.array([1.0, 0.0, 0.0]))
    palm = np.mean(palms, axis=0)
    palm = palm / np.linalg.norm(palm) if np.linalg.norm(palm) > 0.3 else -up
    finger = np.mean(fingers, axis=0)
    finger = finger - (finger @ palm) * palm
    if np.linalg.norm(finger) < 0.3:
        finger = np.cross(palm, up) if abs(palm[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        finger = finger - (finger @ palm) * palm
    return ReachFrame(np.mean(centres, axis=0), palm, finger / np.linalg.norm(finger))
