"""The targets of the dose model: one per unit edge of an obstacle cell that faces an in-map
free cell, at the edge midpoint with the outward unit normal (:func:`edge_targets`; order
and rule in :mod:`disinfect_env.disinfection`).
"""

from __future__ import annotations

import numpy as np

# outward normals of the four edges of a cell, in target order within a cell
_EDGE_NORMALS = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
# (d_row, d_col) of the neighbour across each edge
_EDGE_NEIGHBOUR = np.array([[0, -1], [0, 1], [-1, 0], [1, 0]])
# midpoint offset from the cell's lower-left corner (x, y)
_EDGE_MID = np.array([[0.0, 0.5], [1.0, 0.5], [0.5, 0.0], [0.5, 1.0]])


def edge_targets(occupancy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets of an occupancy grid: (midpoints (T, 2), normals (T, 2), cells (T, 2) [row, col]).

    One target per unit edge of an obstacle cell whose neighbour across the edge is an in-map
    free cell; row-major by cell, then -x, +x, -y, +y.
    """
    occ = np.asarray(occupancy) == 1
    h, w = occ.shape
    padded = np.pad(occ, 1, constant_values=True)  # outside the map: never a free neighbour
    cells = np.argwhere(occ)  # row-major
    if len(cells) == 0:
        empty = np.zeros((0, 2))
        return empty, empty.copy(), np.zeros((0, 2), dtype=np.int64)
    nb = cells[:, None, :] + _EDGE_NEIGHBOUR[None, :, :] + 1
    free_nb = ~padded[nb[..., 0], nb[..., 1]]  # (C, 4)
    ci, ei = np.nonzero(free_nb)  # row-major over (cell, edge): the documented order
    rc = cells[ci]
    mid = np.column_stack([rc[:, 1], rc[:, 0]]).astype(float) + _EDGE_MID[ei]
    return mid, _EDGE_NORMALS[ei].copy(), rc.astype(np.int64)
