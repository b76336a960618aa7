"""What every step shares: the cast's wall, and the checks all parameter records use.

The wall is one record, `WallParams`, held once by `moldtools.core.design.DesignParams` and
handed to each step that needs it (TBT offset, cutting-mesh tips, theta threshold, pull
slack, wall and demolding checks), so no step can run with a wall of its own.

Eq. 1 and the paper's text disagree on the squeezed wall. The text allows "a maximum
acceptable compression on silicone walls of 40 %" of the 2 mm wall: 0.8 mm squeezed away,
1.2 mm left. Eq. 1, theta > 180 - 2 acos((r + 0.8) / (r + 2)), puts 0.8 mm as what is LEFT
(the part's lip passes the axis at r + 0.8), and the paper's general threshold of 106 deg
(r = 4 mm) comes from that reading only (1.2 mm left would give 120 deg). The default
follows Eq. 1: `squeezed_wall_mm` = 0.8, the least wall left where a part slides past the cast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from moldtools.core.errors import InputError


def check_numbers(record, what: str, positive: tuple[str, ...] = (), non_negative: tuple[str, ...] = ()) -> None:
    """InputError naming the first field of `record` (a parameter dataclass) that is not a
    finite number > 0 (`positive`) or >= 0 (`non_negative`); a field that is None means
    "automatic" and passes."""
    for name in positive + non_negative:
        value = getattr(record, name)
        if value is None:
            continue
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        ok = ok and (value > 0 if name in positive else value >= 0)
        if not ok:
            need = "a positive number" if name in positive else "a number >= 0"
            raise InputError(f"{what} parameter {name} = {value!r} must be {need}",
                             fix=f"give {name} as {need} (its default: {_default(record, name)})")


def _default(record, name: str):
    for f in fields(record):
        if f.name == name:
            return f.default
    return None


@dataclass(frozen=True)
class WallParams:
    """wall_mm: the cast's wall, the offset of the lumen (paper 2.2: 2 mm).
    squeezed_wall_mm: the least wall left where a mold part slides past the cast (Eq. 1's
    r + 0.8: 0.8 mm; see the module docstring for the paper's 40 % text)."""

    wall_mm: float = 2.0
    squeezed_wall_mm: float = 0.8

    def validate(self) -> None:
        check_numbers(self, "wall", positive=("wall_mm", "squeezed_wall_mm"))
        if not self.squeezed_wall_mm < self.wall_mm:
            raise InputError(f"the squeezed wall ({self.squeezed_wall_mm} mm) must be thinner than the wall "
                             f"({self.wall_mm} mm)", fix="give e.g. --squeezed-wall-mm 0.8 for a 2 mm wall")
