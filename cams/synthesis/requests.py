"""What ``cams synthesize`` is asked to do, one request or a batch file of them, and the files
each request gives (made in a worker, written by the caller: a Ray cluster's nodes need not
share a disk).

A batch file is JSON: a list of requests, each an object with ``"object"`` (a URDF, a mesh or
``CATEGORY[:SEED]``) and optionally ``"goals"``, ``"start_hand"`` (file paths, relative to
the batch file's folder), ``"samples"``, ``"seed"``, ``"method"``, ``"category"``,
``"checkpoint"`` (the planner), ``"baseline"`` (a baseline's checkpoint) and ``"package_dir"``.
Unknown keys are refused.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from cams.errors import InvalidInputError

__all__ = ["Request", "SampleFiles", "read_batch", "run_request"]


@dataclass(frozen=True)
class Request:
    """One synthesis: an object, its goals and start hand, how many samples."""

    object: str
    goals: str | None = None
    start_hand: str | None = None
    samples: int = 1
    seed: int = 0
    method: str = "cams"
    category: str | None = None
    checkpoint: str | None = None
    baseline: str | None = None
    package_dir: str | None = None

    @property
    def label(self) -> str:
        return f"{self.object} (seed {self.seed})"

    @property
    def stem(self) -> str:
        """The outputs' name: the file's stem, or ``CATEGORY-SEED`` for a built-in instance."""
        if os.path.exists(self.object):
            return Path(self.object).stem
        return self.object.replace(":", "-")


@dataclass(frozen=True)
class SampleFiles:
    """One sample's outputs: file name -> bytes (the motion file last), and its scores."""

    files: dict[str, bytes]
    scores: dict[str, Any] | None


def read_batch(path: str | os.PathLike[str]) -> list[Request]:
    """The requests of a batch file (module docstring).

    Raises:
        FileNotFoundError: no file.
        InvalidInputError: not a list of valid requests (the first problem named).
    """
    where = os.fspath(path)
    folder = Path(path).resolve().parent
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise InvalidInputError(f"{where} is not JSON: {err}") from None
    if not isinstance(data, list) or not data:
        raise InvalidInputError(f"{where}: a batch file is a non-empty list of requests")
    known = {f.name: f.type for f in fields(Request)}
    requests = []
    for k, entry in enumerate(data):
        if not isinstance(entry, dict) or "object" not in entry:
            raise InvalidInputError(f"{where}: request {k} is not an object with an 'object'")
        unknown = sorted(set(entry) - set(known))
        if unknown:
            raise InvalidInputError(f"{where}: request {k} has unknown keys {unknown}")
        for key in ("samples", "seed"):
            value = entry.get(key, 1 if key == "samples" else 0)
            if isinstance(value, bool) or not isinstance(value, int) or value < (key == "samples"):
                raise InvalidInputError(f"{where}: request {k}'s {key} must be a whole number")
        for key in ("object", "goals", "start_hand", "method", "category", "checkpoint",
                    "baseline", "package_dir"):  # fmt: skip
            if key in entry and not isinstance(entry[key], str):
                raise InvalidInputError(f"{where}: request {k}'s {key} must be text")
        for key in ("goals", "start_hand", "checkpoint", "baseline", "package_dir"):
            if key in entry:
                entry = {**entry, key: os.fspath(folder / entry[key])}
        spec = entry["object"]
        if os.path.exists(folder / spec) and not os.path.isabs(spec):
            entry = {**entry, "object": os.fspath(folder / spec)}
        requests.append(Request(**entry))
    return requests


def run_request(
    request: Request,
    hand: str = "builtin",
    mano_dir: str | None = None,
    effort: float = 1.0,
    preview: bool = True,
    score: bool = False,
    progress: Any = None,
) -> list[SampleFiles]:
    """Synthesize ``request`` and make each sample's files (motion, and with ``preview`` the
    GLB, PNG filmstrip and GIF), with its Pen / Mov / Art when ``score``."""
    from cams.motion import hand_vertices, motion_bytes
    from cams.objects.examples import example_goal_document
    from cams.objects.goals import load_goals, parse_goals
    from cams.objects.resolve import resolve_object
    from cams.synthesis.optimize import SynthesisSettings
    from cams.synthesis.start import load_start_hand
    from cams.synthesis.synthesize import synthesize
    from cams.viz.preview import preview_files

    obj = resolve_object(request.object, request.category, request.package_dir)
    goals = (
        parse_goals(example_goal_document(obj.category), obj)
        if request.goals is None
        else load_goals(request.goals, obj)
    )
    start = None if request.start_hand is None else load_start_hand(request.start_hand)
    results = synthesize(
        obj,
        goals,
        start,
        samples=request.samples,
        seed=request.seed,
        method=request.method,
        planner=request.checkpoint,
        baseline=request.baseline,
        hand=hand,
        mano_dir=mano_dir,
        settings=SynthesisSettings().scaled(effort),
        threads=1,  # the same bits in this process, a worker or a Ray task
        progress=progress,
    )
    out = []
    for result in results:
        motion = result.motion
        name = f"{request.stem}-{motion.method}-s{motion.seed}"
        files = {}
        if preview:
            files = {name + suffix: data for suffix, data in preview_files(motion).items()}
        files[name + ".npz"] = motion_bytes(motion)  # last: it says the sample is complete
        scores = None
        if score:
            from cams.metrics import score_sequence

            found = score_sequence(
                motion.object,  # its part frames may be turned (ArticulatedObject.aligned_to_rest)
                hand_vertices(motion, mano_dir),
                motion.part_poses,
                motion.joint_values,
                motion.joint_names,
            )
            scores = {
                "file": name + ".npz",
                "pen_percent": found.pen_percent,
                "mov": found.mov,
                "art": found.art,
            }
        out.append(SampleFiles(files, scores))
    return out
