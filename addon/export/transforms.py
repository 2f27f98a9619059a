"""Which object and light transforms can be rendered: a broken file or driver can hold inf/NaN,
and Blender stores an infinite location as FLT_MAX, so coordinates beyond MAX_COORD are broken,
not big (a light there overflowed the light tree's bounds)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt
    from mathutils import Matrix

MAX_COORD = 1e30


def usable(m: npt.ArrayLike | Matrix) -> bool:
    """True if every entry of the matrix (numpy, mathutils or nested lists) is finite and below MAX_COORD."""
    a = np.asarray(m, dtype=np.float64)
    return bool(np.isfinite(a).all() and np.abs(a).max() < MAX_COORD)
