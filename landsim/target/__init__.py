"""The coded ground target: the marker (ring code, geometry) and target layouts.

* :mod:`landsim.target.markers` -- the 14-bit ring code, its ID table, the
  marker's geometry and painting;
* :mod:`landsim.target.layout` -- a target (board, marker placements, print
  sheet) loaded from ``targets/*.toml``, its texture and printable sheets.
"""

from landsim.target.layout import (
    MarkerPlacement,
    SheetSpec,
    Target,
    board_image,
    builtin_target_names,
    load_target,
    target_from_dict,
    write_sheet,
)

__all__ = [
    "MarkerPlacement",
    "SheetSpec",
    "Target",
    "board_image",
    "builtin_target_names",
    "load_target",
    "target_from_dict",
    "write_sheet",
]
