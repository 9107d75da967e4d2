"""Objects and their goals: parts and joints, URDF and mesh I/O, goal sequences, trajectories.

Importing this package imports neither torch nor the Rust engine: a part's engine mesh
(:meth:`Part.engine_mesh`) imports :mod:`cams.geometry` when it is first asked for.
"""

from cams.objects.goals import GoalSequence, Stage, State, load_goals, parse_goals, write_goals
from cams.objects.model import CATEGORIES, ArticulatedObject, Joint, Normalization, Part
from cams.objects.resolve import resolve_object
from cams.objects.trajectory import ObjectTrajectory, bezier_ease, object_trajectory
from cams.objects.urdf import load_mesh_object, load_object, load_urdf, write_urdf

__all__ = [
    "CATEGORIES",
    "ArticulatedObject",
    "GoalSequence",
    "Joint",
    "Normalization",
    "ObjectTrajectory",
    "Part",
    "Stage",
    "State",
    "bezier_ease",
    "load_goals",
    "load_mesh_object",
    "load_object",
    "load_urdf",
    "object_trajectory",
    "parse_goals",
    "resolve_object",
    "write_goals",
    "write_urdf",
]
