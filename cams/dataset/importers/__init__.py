"""Importers of captured demonstrations into CAMS motions: the HOI4D layout
(:mod:`cams.dataset.importers.hoi4d`) and the released CAMS meta files
(:mod:`cams.dataset.importers.released`). Each returns an
:class:`~cams.dataset.importers.common.Imported`: the motions read and what was skipped, why.
"""

from cams.dataset.importers.common import (
    BUILTIN_STAND_IN_SHAPE,
    FittedJoint,
    Imported,
    fit_revolute_joint,
    table_frame,
)
from cams.dataset.importers.hoi4d import import_hoi4d
from cams.dataset.importers.released import import_released

__all__ = [
    "BUILTIN_STAND_IN_SHAPE",
    "FittedJoint",
    "Imported",
    "fit_revolute_joint",
    "import_hoi4d",
    "import_released",
    "table_frame",
]
