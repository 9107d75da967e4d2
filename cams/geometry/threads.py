"""How many threads the engine's batch queries use: one policy, checked before Rust sees it.

The engine builds its thread pool on the first parallel batch (and again in a forked child).
A count above :func:`max_num_threads` is refused: starting thousands of threads takes minutes
and buys nothing.
"""

from __future__ import annotations

import numbers
import os

from cams import _geom
from cams.constants import MAX_THREADS_PER_CORE
from cams.errors import InvalidInputError
from cams.jobs import available_cores

__all__ = ["max_num_threads", "num_threads", "set_num_threads"]

#: The environment variable that sets the default thread count.
THREADS_VARIABLE = "CAMS_NUM_THREADS"

# Whether the thread count was chosen in this process (or in the parent it was forked from):
# the default is read from the environment once, on first use.
_configured = False


def max_num_threads() -> int:
    """The most engine threads accepted: ``MAX_THREADS_PER_CORE`` per usable core."""
    return MAX_THREADS_PER_CORE * available_cores()


def _checked(threads: object, what: str) -> int:
    """``threads`` as an int in ``0..=max_num_threads()``, or InvalidInputError naming ``what``."""
    limit = max_num_threads()
    rule = (
        f"{what} must be a whole number from 0 (one thread per core) to {limit} "
        f"({MAX_THREADS_PER_CORE} per core on this machine's {available_cores()} usable cores)"
    )
    # numbers.Integral takes numpy integers too; a bool is an int to Python, not a count here.
    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral):
        raise InvalidInputError(f"{rule}, got {threads!r}")
    count = int(threads)
    if not 0 <= count <= limit:
        raise InvalidInputError(f"{rule}, got {count}")
    return count


def _default_threads() -> int:
    """``$CAMS_NUM_THREADS`` when set (checked like an argument), else the usable cores."""
    raw = os.environ.get(THREADS_VARIABLE, "").strip()
    if not raw:
        return available_cores()
    try:
        value: object = int(raw)
    except ValueError:
        value = raw
    count = _checked(value, f"${THREADS_VARIABLE}")
    return count or available_cores()


def set_num_threads(threads: int) -> None:
    """Set how many threads the engine's batch queries use.

    Args:
        threads: 1 to :func:`max_num_threads`; 0 means the default: ``$CAMS_NUM_THREADS``
            when set, else one thread per usable core.

    Raises:
        InvalidInputError: ``threads`` (or ``$CAMS_NUM_THREADS``, for 0) is not a whole number
            in that range.
    """
    global _configured
    count = _checked(threads, "threads")
    _geom.set_num_threads(count or _default_threads())
    _configured = True


def ensure_configured() -> None:
    """Apply the default thread count once, before the first batch of this process."""
    if not _configured:
        set_num_threads(0)


def num_threads() -> int:
    """How many threads the engine's batch queries use."""
    ensure_configured()
    return _geom.num_threads()
