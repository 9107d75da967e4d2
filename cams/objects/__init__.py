"""Objects and their goals: parts and joints, URDF and mesh I/O, goal sequences, trajectories."""

from cams.objects.goals import GoalSequence, Stage, State, load_goals, parse_goals, write_goals
from cams.objects.model import CATEGORIES, ArticulatedObject, Joint, Normalization, Part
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
    "write_goals",
    "write_urdf",
]
