"""UV-C dose model (and an optional spray model) on the obstacle faces of a grid map.

The paper (Sect. 1-2) motivates adaptive speed by the UV-C dose and spray deposit that
obstacles receive; it gives no dose formula, so this module implements the standard
point-source model used for UV-C disinfection robots (e.g. Kowalski, "Ultraviolet Germicidal
Irradiation Handbook", Springer 2009: inverse-square law with Lambert's cosine at the
receiving surface; docs/design.md, "Metrics": coverage).

Targets
-------
One target per unit edge of an obstacle cell whose neighbour across that edge is a free cell
of the map, placed at the edge midpoint with the outward unit normal (pointing into the free
cell). Edges between two obstacle cells and edges of obstacle cells on the map border are not
targets; the map border itself is not a target. Targets are ordered row-major by cell, and
within a cell -x, +x, -y, +y.

Irradiance (point lamp at the robot position L, target midpoint M, normal n)
----------------------------------------------------------------------------
    u = L - M,   cos(theta) = (u . n) / |u|,   d = max(|u| * cell_size, min_distance_m)

    E = P cos(theta) / (4 pi d^2)     [W/m^2]   if cos(theta) > 0 and M is visible from L,
    E = 0                                       otherwise,

P being the lamp's UV-C radiant power (W). Dose H = integral of E dt [J/m^2], accumulated as
``H += E(L_k) dt`` for every physics-step lamp position L_k in order (so one call with K
positions gives bit-for-bit the same dose as K calls with one position). Coverage is the
fraction of targets with H >= target_dose (100 J/m^2 = 10 mJ/cm^2 by default). Biasin et al.
(2021) report about 3-log (99.9 %) inactivation of SARS-CoV-2 at 3.7 mJ/cm^2 (254 nm, virus in
liquid; dried films on surfaces need more), so the default target is a margin above that
3-log dose, not a D90.

Visibility (exact line of sight)
--------------------------------
The obstacles are the closed boxes of ``GridMap.boxes`` (merged obstacle cells plus the four
walls just outside the map). M is visible from L iff

1. L lies strictly in front of the target's edge, (L - M) . n > 0 (this is cos(theta) > 0), and
2. the closed segment [L, M] meets no box other than the target's own box.

The target's own box needs no test: it lies in the half-plane (x - M) . n <= 0, and under
condition 1 every point of the segment except M is strictly in front of it, so the segment
meets the own box in M alone (the endpoint lying on its own face is not an occlusion). No other
box contains M (it is the midpoint of an edge between an obstacle cell and a free cell). Every
other box counts as closed, as in the planning geometry rule: a segment that touches another
box, grazes its corner or runs along its face is blocked; in particular light does not pass
through the zero-width gap between two obstacle cells that share only a corner. A lamp on or
inside an obstacle box sees nothing: it is not in front of that box's own faces (the box lies
behind each of them), and every other segment starts on the box. (A robot's centre never gets
there: its radius keeps it off the obstacles.) A lamp exactly on the line of a target's edge has
cos(theta) = 0 and gives that target nothing.

The segment-box test is the separating-axis theorem for closed convex sets: the segment and an
axis-aligned box are disjoint iff their bounding boxes are disjoint (x or y axis) or all four
box corners lie strictly on one side of the segment's line. The side test is the sign of the
cross product u x (corner - M); box corners and midpoints are small dyadic numbers, so
(corner - M) is exact and the test is exact whenever the lamp coordinates are short dyadic
numbers (integers, halves, quarters, ...: every grazing case in the tests); for general
positions the decision can differ from the real-number one only for lamps within a relative
~1e-16 of a shadow boundary.

Spray (optional, :class:`SprayConfig`)
--------------------------------------
A nozzle at the robot deposits ``rate`` (deposit units per second) on every target whose
distance |u| * cell_size is at most ``radius_m``; with ``line_of_sight`` the target must also be
visible as above (in front and unoccluded). Spray coverage is the fraction of targets whose
deposit reaches ``target_deposit``.

Implementation
--------------
The fast path is numba (``fastmath=False``: IEEE arithmetic, deterministic, bit-identical
across processes). Occlusion is tested exactly in one of two ways, which agree (except, as said
above, possibly for lamps within rounding of a shadow boundary):

* per-cell candidate lists (default): on a lamp's first visit to a grid cell F, every target
  gets the boxes that could meet a segment from any point of F to it (a superset, proven by
  exact certificates that the others miss hull(F + {M})); typically about one box, so a
  step costs little more than the irradiance arithmetic. The lists are built lazily, shared
  by all models of the same occupancy (cached) and capped in memory;
* a column sweep over the occupancy grid (lamps outside the map, cells beyond the memory
  cap, maps too large for the lists): the rows the segment can touch in each column are
  over-approximated and each obstacle cell there gets the exact test.

A pure numpy reference (``backend="numpy"``) uses neither: it takes the unit obstacle squares
and :func:`disinfect_env.geometry.segment_distances` (distance > 0 means visible), and serves
the tests as an independent check of the kernel.

Modules
-------
* :mod:`~disinfect_env.disinfection.config`: :class:`UVConfig` and :class:`SprayConfig`.
* :mod:`~disinfect_env.disinfection.targets`: :func:`edge_targets`.
* :mod:`~disinfect_env.disinfection.kernels`: the numba kernels and their inputs
  (:class:`KernelStatus`, :class:`DoseParams`, :class:`DoseGeometry`, :class:`CellLists`).
* :mod:`~disinfect_env.disinfection.occlusion`: the per-map precomputation (candidate lists)
  and its cache.
* :mod:`~disinfect_env.disinfection.model`: :class:`DoseModel`.
"""

from __future__ import annotations

from disinfect_env.disinfection.config import SprayConfig, UVConfig
from disinfect_env.disinfection.model import DoseModel
from disinfect_env.disinfection.targets import edge_targets

__all__ = [
    "UVConfig",
    "SprayConfig",
    "DoseModel",
    "edge_targets",
]
