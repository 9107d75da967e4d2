"""The example goal files that ship with CAMS, one per category's task (cams/data/goals/).

Joint values there are fractions of the joint's range and root motions are offsets, so one file
fits every instance of its category. Each category's task joint has a fixed name:
:data:`TASK_JOINT`.
"""

import json
from importlib import resources
from typing import Any

from cams.errors import GoalError
from cams.objects.goals import GoalSequence, parse_goals
from cams.objects.model import CATEGORIES, ArticulatedObject

__all__ = ["TASK_JOINT", "example_goal_document", "example_goals"]

#: The name of the joint each category's task moves (kettles have none: they are rigid).
TASK_JOINT = {
    "laptop": "lid_hinge",
    "bucket": "handle_hinge",
    "scissors": "pivot",
    "pliers": "pivot",
    "kettle": None,
}


def example_goal_document(category: str) -> dict[str, Any]:
    """The parsed JSON of the category's example goal file."""
    if category not in CATEGORIES:
        from cams.errors import InvalidInputError

        raise InvalidInputError(f"unknown category {category!r}; CAMS knows {sorted(CATEGORIES)}")
    path = resources.files("cams") / "data" / "goals" / f"{category}.json"
    document: dict[str, Any] = json.loads(path.read_text())
    return document


def example_goals(obj: ArticulatedObject) -> GoalSequence:
    """The example task of ``obj``'s category, checked against ``obj``.

    Raises:
        GoalError: the example does not fit ``obj`` (e.g. a rigid mesh given an articulated
            category): the problems, then a last one that says to give a goal file.
    """
    try:
        return parse_goals(example_goal_document(obj.category), obj)
    except GoalError as err:
        raise GoalError(
            [
                *err.problems,
                f"the {obj.category} example task does not fit this object; give a goal "
                "file for it (--goals on the command line)",
            ]
        ) from None
