"""Small private helpers of the navigation env: the bounded LRU cache of per-map bundles and
distance fields, the per-map bundle itself (lidar, dose model, navigation grid), the
proximity cost's intrusion, angle wrapping and the map span of a generator (for the default
horizon).
"""

from __future__ import annotations

import inspect
import math
from collections import OrderedDict
from typing import NamedTuple

import numpy as np

from disinfect_env.disinfection import DoseModel
from disinfect_env.lidar import Lidar
from disinfect_env.maps import GENERATORS, GridMap


class _LRU(OrderedDict):
    """A tiny bounded cache (keeps memory flat when maps are drawn at random)."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key]
        val = make()
        self[key] = val
        while len(self) > self.size:
            self.popitem(last=False)
        return val

    def __reduce__(self):
        return (self.__class__, (self.size,), None, None, iter(self.items()))


def _intrusion(gap: float, margin: float) -> float:
    """(margin - gap) / margin clipped to [0, 1]: 0 at or beyond the margin, 1 at contact."""
    if margin <= 0.0 or gap >= margin:
        return 0.0
    return 1.0 if gap <= 0.0 else (margin - gap) / margin


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _generator_span_m(kind: str) -> float:
    """Height + width (m) of the maps a generator draws with its default size."""
    p = inspect.signature(GENERATORS[kind]).parameters
    cell = p["cell_size"].default if "cell_size" in p else 1.0
    return (p["height"].default + p["width"].default) * float(cell)


class _Bundle(NamedTuple):
    grid: GridMap
    lidar: Lidar
    dose_model: DoseModel
    nav_grid: GridMap
    boxes: np.ndarray
    #: BoxIndex.arrays (margin 0) for each step's clearance on maps with many boxes (None:
    #: every box is tested)
    clear_index: tuple | None = None
