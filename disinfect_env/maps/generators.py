"""Random map generators, each deterministic for a given ``rng`` state:
:func:`random_blocks` (rectangular blocks up to a density), :func:`rooms` (rooms joined by
doors, with furniture), :func:`maze` (a perfect maze), :func:`ward` (a hospital ward in
metres), the four collected by kind in ``GENERATORS``, and :func:`floor_plan` (a multi-room
building in metres, at any resolution).
"""

from __future__ import annotations

import numpy as np

from disinfect_env.checks import check_positive
from disinfect_env.maps.grid import GridMap, Point, random_query


def _with_endpoints(occ: np.ndarray, rng: np.random.Generator, name: str,
                    start: Point | None, goal: Point | None, cell_size: float) -> GridMap:
    """Attach start/goal (given, or drawn as a far-apart reachable pair) to an occupancy."""
    grid = GridMap(occ, None, None, cell_size, name)
    if start is not None and goal is not None:
        occ = occ.copy()
        for p in (start, goal):
            occ[grid.cell_of(p)] = 0
        grid = GridMap(occ, None, None, cell_size, name)
        return grid.replace(start=start, goal=goal)
    s, g = random_query(grid, rng)
    return grid.replace(start=s, goal=g)


def random_blocks(
    height: int = 20,
    width: int = 20,
    density: float = 0.25,
    rng: np.random.Generator | None = None,
    max_block: int = 4,
    start: Point | None = None,
    goal: Point | None = None,
    cell_size: float = 1.0,
) -> GridMap:
    """Random rectangular blocks (1..max_block cells a side) until ``density`` is reached.

    With ``start``/``goal`` given those cells are kept free (the query may be unreachable);
    otherwise a reachable pair is drawn. Deterministic for a given ``rng`` state.
    """
    if not 0.0 <= density < 1.0:
        raise ValueError(f"density must be in [0, 1), got {density}")
    if height < 2 or width < 2:
        raise ValueError("a map needs at least 2 x 2 cells")
    rng = np.random.default_rng(0) if rng is None else rng
    occ = np.zeros((height, width), dtype=np.int8)
    target = density * height * width
    while occ.sum() < target:
        bh = rng.integers(1, min(max_block, height) + 1)
        bw = rng.integers(1, min(max_block, width) + 1)
        r = rng.integers(0, height - bh + 1)
        c = rng.integers(0, width - bw + 1)
        occ[r:r + bh, c:c + bw] = 1
    return _with_endpoints(occ, rng, f"blocks{height}x{width}", start, goal, cell_size)


def rooms(
    height: int = 30,
    width: int = 30,
    rng: np.random.Generator | None = None,
    room: int = 10,
    door: int = 2,
    furniture: float = 0.08,
    cell_size: float = 1.0,
) -> GridMap:
    """Rooms of about ``room`` cells joined by doors ``door`` cells wide, with furniture."""
    rng = np.random.default_rng(0) if rng is None else rng
    if room < door + 3:
        raise ValueError("room must be at least door + 3 cells")
    occ = np.zeros((height, width), dtype=np.int8)
    walls_r = list(range(room, height - 2, room))
    walls_c = list(range(room, width - 2, room))
    for r in walls_r:
        occ[r, :] = 1
    for c in walls_c:
        occ[:, c] = 1
    # one door in each wall segment between crossings
    rb = [-1, *walls_r, height]
    cb = [-1, *walls_c, width]
    for r in walls_r:
        for c0, c1 in zip(cb[:-1], cb[1:], strict=True):
            if c1 - c0 - 1 >= door:
                d = rng.integers(c0 + 1, c1 - door + 1)
                occ[r, d:d + door] = 0
    for c in walls_c:
        for r0, r1 in zip(rb[:-1], rb[1:], strict=True):
            if r1 - r0 - 1 >= door:
                d = rng.integers(r0 + 1, r1 - door + 1)
                occ[d:d + door, c] = 0
    # furniture: small blocks not touching walls or doors
    target = furniture * height * width + occ.sum()
    tries = 0
    while occ.sum() < target and tries < 1000:
        tries += 1
        bh, bw = rng.integers(1, 4, size=2)
        r = rng.integers(1, height - bh)
        c = rng.integers(1, width - bw)
        if occ[max(r - 1, 0):r + bh + 1, max(c - 1, 0):c + bw + 1].any():
            continue
        occ[r:r + bh, c:c + bw] = 1
    return _with_endpoints(occ, rng, f"rooms{height}x{width}", None, None, cell_size)


def maze(
    height: int = 21,
    width: int = 21,
    rng: np.random.Generator | None = None,
    cell_size: float = 1.0,
) -> GridMap:
    """A perfect maze (randomised depth-first carving on the odd cells)."""
    rng = np.random.default_rng(0) if rng is None else rng
    if height < 3 or width < 3:
        raise ValueError("a maze needs at least 3 x 3 cells")
    occ = np.ones((height, width), dtype=np.int8)
    nr, nc = (height - 1) // 2, (width - 1) // 2
    seen = np.zeros((nr, nc), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    occ[1, 1] = 0
    while stack:
        r, c = stack[-1]
        nbrs = [
            (r + dr, c + dc)
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= r + dr < nr and 0 <= c + dc < nc and not seen[r + dr, c + dc]
        ]
        if not nbrs:
            stack.pop()
            continue
        r2, c2 = nbrs[rng.integers(len(nbrs))]
        seen[r2, c2] = True
        occ[2 * r2 + 1, 2 * c2 + 1] = 0
        occ[r + r2 + 1, c + c2 + 1] = 0
        stack.append((r2, c2))
    start = GridMap.cell_center(1, 1)
    goal = GridMap.cell_center(2 * (nr - 1) + 1, 2 * (nc - 1) + 1)
    return GridMap(occ, start, goal, cell_size, f"maze{height}x{width}")


def ward(
    height: int = 200,
    width: int = 200,
    rng: np.random.Generator | None = None,
    cell_size: float = 0.1,
) -> GridMap:
    """A hospital ward: an east-west corridor with patient rooms on either side.

    Sizes are in metres, turned into cells with ``cell_size`` (0.1 m by default, so the
    default 200 x 200 cells is a 20 m x 20 m ward): walls 0.2 m thick (the outer wall too),
    a corridor about 2 m wide, rooms 3.6-4.8 m wide (the last one takes the remainder), each
    with a 1 m door on the corridor, one bed (0.9 m x 2.0 m, head to the outer wall) per
    full 2.4 m of width, a bedside cabinet (0.5 m) beside each bed head and a chair
    (0.5 m) placed at random in the room, away from the door. Trolleys (0.6 m x 1.0 m)
    stand along the corridor walls between doors. The start is at the corridor's west end,
    the goal in the middle of the free floor of the easternmost room on the far side.
    Deterministic for a given ``rng`` state.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    cs = check_positive("cell_size", cell_size, wrong_type=TypeError)

    def m(x: float) -> int:
        return max(1, int(round(x / cs)))

    wall, corr, door = m(0.2), m(2.0), m(1.0)
    depth_min = m(2.6)
    if height < 2 * wall + corr + 2 * (wall + depth_min) or width < 2 * wall + m(3.6):
        raise ValueError(
            f"a ward needs at least {2 * wall + corr + 2 * (wall + depth_min)} x "
            f"{2 * wall + m(3.6)} cells at cell_size {cs:g}, got {height} x {width}"
        )
    occ = np.zeros((height, width), dtype=np.int8)
    occ[:wall, :] = 1
    occ[-wall:, :] = 1
    occ[:, :wall] = 1
    occ[:, -wall:] = 1
    c0 = (height - corr) // 2  # first corridor row
    c1 = c0 + corr  # first row past the corridor
    occ[c0 - wall:c0, :] = 1
    occ[c1:c1 + wall, :] = 1
    # (first row, last row + 1, row of the room's side of its corridor wall, outer side)
    sides = [(wall, c0 - wall, "low"), (c1 + wall, height - wall, "high")]
    rooms_out = []
    for r_lo, r_hi, side in sides:
        x = wall
        while x < width - wall:
            w_room = m(float(rng.uniform(3.6, 4.8)))
            if width - wall - (x + w_room) < m(3.6):
                w_room = width - wall - x
            x1 = x + w_room
            if x1 < width - wall:
                occ[r_lo:r_hi, x1:x1 + wall] = 1
            rooms_out.append((r_lo, r_hi, x, x1, side))
            x = x1 + wall
    for r_lo, r_hi, x0, x1, side in rooms_out:
        span = x1 - x0
        d0 = int(rng.integers(x0 + m(0.3), max(x0 + m(0.3), x1 - door - m(0.3)) + 1))
        wall_rows = slice(r_hi, r_hi + wall) if side == "low" else slice(r_lo - wall, r_lo)
        occ[wall_rows, d0:d0 + door] = 0
        # beds: head against the outer wall, 0.9 m wide, 1.5 m apart centre to centre or more
        n_beds = max(1, int(span * cs // 2.4))
        bw, bl = m(0.9), m(2.0)
        pitch = span // n_beds
        for b in range(n_beds):
            bx = x0 + b * pitch + (pitch - bw) // 2
            if side == "low":
                rows = slice(r_lo, r_lo + bl)
                cab = slice(r_lo, r_lo + m(0.5))
            else:
                rows = slice(r_hi - bl, r_hi)
                cab = slice(r_hi - m(0.5), r_hi)
            occ[rows, bx:bx + bw] = 1
            cx = bx + bw + m(0.1)
            if cx + m(0.5) < x1 - m(0.6):
                occ[cab, cx:cx + m(0.5)] = 1
        # a chair somewhere free, 0.6 m from everything and not near the door
        ch = m(0.5)
        for _ in range(30):
            rr = int(rng.integers(r_lo + m(0.6), max(r_lo + m(0.6), r_hi - ch - m(0.6)) + 1))
            cc = int(rng.integers(x0 + m(0.6), max(x0 + m(0.6), x1 - ch - m(0.6)) + 1))
            pad = m(0.6)
            near_door = abs(cc - d0) < door + pad and (
                (side == "low" and rr + ch > r_hi - m(1.5))
                or (side == "high" and rr < r_lo + m(1.5))
            )
            if near_door or occ[rr - pad:rr + ch + pad, cc - pad:cc + ch + pad].any():
                continue
            occ[rr:rr + ch, cc:cc + ch] = 1
            break
    # trolleys along the corridor walls, not in front of a door
    tw, tl = m(0.6), m(1.0)
    door_free = np.zeros(width, dtype=bool)  # columns in front of some door (either side)
    for r_lo, r_hi, x0, x1, side in rooms_out:
        row = r_hi if side == "low" else r_lo - 1
        cols = np.flatnonzero(occ[row, x0:x1] == 0) + x0
        if len(cols):
            door_free[max(cols.min() - m(0.5), 0):cols.max() + m(0.5) + 1] = True
    n_trolleys = int(rng.integers(1, max(2, width * cs // 6) + 1))
    for _ in range(n_trolleys):
        for _ in range(20):
            cc = int(rng.integers(wall + m(1.5), width - wall - tl - m(0.5)))
            if door_free[cc:cc + tl].any():
                continue
            rows = slice(c0, c0 + tw) if rng.random() < 0.5 else slice(c1 - tw, c1)
            # keep the corridor passable: nothing else in it within 1.5 m along it
            if occ[c0:c1, cc - m(1.5):cc + tl + m(1.5)].any():
                continue
            occ[rows, cc:cc + tl] = 1
            break
    grid = GridMap(occ, None, None, cs, f"ward{height}x{width}")
    start = GridMap.cell_center((c0 + c1) // 2, wall + m(0.5))
    far = [r for r in rooms_out if r[4] == "high"][-1]
    r_lo, r_hi, x0, x1, _ = far
    free = np.argwhere(occ[r_lo:r_hi, x0:x1] == 0) + (r_lo, x0)
    centre = np.array([(r_lo + r_hi) / 2, (x0 + x1) / 2])
    goal_rc = free[np.argmin(np.hypot(*(free - centre).T))]
    goal = GridMap.cell_center(int(goal_rc[0]), int(goal_rc[1]))
    if occ[grid.cell_of(start)] == 1 or not grid.is_reachable(start, goal):
        start, goal = random_query(grid, rng)  # pragma: no cover - layouts always connect
    return grid.replace(start=start, goal=goal)


def floor_plan(
    width_m: float = 40.0,
    height_m: float = 40.0,
    cell_size: float = 0.05,
    rng: np.random.Generator | None = None,
    door_m: tuple[float, float] = (0.8, 1.0),
    clearance_m: float = 0.4,
) -> GridMap:
    """A multi-room building floor plan in metres, rasterised at ``cell_size``.

    Like a ROS ``map_server`` map of an office or hospital floor: a 0.2 m outer wall, 0.1 m
    interior walls, east-west corridors 1.8 m wide every 11-13 m joined by a north-south
    corridor at either end (so the corridors form loops), offices 3-5 m wide and 4-5.6 m
    deep on both sides of each corridor, each with a door on its corridor ``door_m`` wide
    (uniform in the range, default 0.8-1.0 m), a door into its neighbour in one case in
    three, and furniture: a desk (0.7 m x 1.4 m) against the back wall and a cabinet
    (0.4 m x 0.8 m) in a corner away from the door.

    Start and goal are two offices far apart, found by a double sweep over the cells whose
    centre is provably farther than ``clearance_m`` from every obstacle (so the query
    is feasible at the env's clearance): the office geodesically farthest from the west
    corridor's end, then the office farthest from that one, each at its most open cell
    (farthest from any obstacle). Deterministic for a given
    ``rng`` state. At 0.05 m the default 40 m x 40 m is 800 x 800 cells, about 500k free.
    """
    from scipy.ndimage import distance_transform_edt

    from disinfect_env.envs.kernels import geodesic_distance_field

    rng = np.random.default_rng(0) if rng is None else rng
    cs = check_positive("cell_size", cell_size, wrong_type=TypeError)
    lo_d, hi_d = (float(v) for v in door_m)
    if not 0.0 < lo_d <= hi_d:
        raise ValueError(f"door_m must be (low, high) with 0 < low <= high, got {door_m}")
    if width_m < 12.0 or height_m < 12.0:
        raise ValueError(f"a floor plan needs at least 12 m x 12 m, got {width_m} x {height_m}")

    def m(x: float) -> int:
        return max(1, int(round(x / cs)))

    h, w = m(height_m), m(width_m)
    outer, inner, corr = m(0.2), m(0.1), m(1.8)
    occ = np.zeros((h, w), dtype=np.int8)
    occ[:outer, :] = 1
    occ[-outer:, :] = 1
    occ[:, :outer] = 1
    occ[:, -outer:] = 1
    # north-south corridors at both ends: x in [outer, outer + corr) and its mirror
    x_lo, x_hi = outer + corr, w - outer - corr  # the office block between them
    occ[outer:h - outer, x_lo:x_lo + inner] = 1
    occ[outer:h - outer, x_hi - inner:x_hi] = 1
    # east-west corridors: bands of (office, corridor, office) 11-13 m deep, the offices of
    # neighbouring bands back to back; the bands split the height between them
    inside = h - 2 * outer
    n_bands = max(1, int(round(inside / m(12.0))))
    sizes = rng.uniform(11.0, 13.0, size=n_bands)
    cuts = np.round(np.cumsum(sizes) / sizes.sum() * (inside - (n_bands - 1) * inner)).astype(int)
    corridors = []
    office_id = np.zeros((h, w), dtype=np.int64)  # 0: not in an office
    y = outer
    for k in range(n_bands):
        band = int(cuts[k] - (cuts[k - 1] if k else 0))
        c0 = y + (band - corr) // 2
        corridors.append((c0, c0 + corr, y, y + band))
        y += band
        if k + 1 < n_bands:
            occ[y:y + inner, x_lo:x_hi] = 1  # the wall between two bands
            y += inner
    for c0, c1, b0, b1 in corridors:
        occ[c0 - inner:c0, x_lo:x_hi] = 1
        occ[c1:c1 + inner, x_lo:x_hi] = 1
        occ[c0:c1, x_lo:x_lo + inner] = 0  # corridor ends open onto the end corridors
        occ[c0:c1, x_hi - inner:x_hi] = 0
        for r_lo, r_hi, side in ((b0, c0 - inner, "low"), (c1 + inner, b1, "high")):
            if r_hi - r_lo < m(2.5):
                occ[r_lo:r_hi, x_lo:x_hi] = 1  # too shallow for an office: a service duct
                continue
            x = x_lo + inner
            offices = []
            while x < x_hi - inner:
                wo = m(float(rng.uniform(3.0, 5.0)))
                if x_hi - inner - (x + wo) < m(3.0):
                    wo = x_hi - inner - x
                offices.append((x, x + wo))
                if x + wo < x_hi - inner:
                    occ[r_lo:r_hi, x + wo:x + wo + inner] = 1
                x += wo + inner
            for k, (o0, o1) in enumerate(offices):
                office_id[r_lo:r_hi, o0:o1] = office_id.max() + 1
                dw = m(float(rng.uniform(lo_d, hi_d)))
                d0 = int(rng.integers(o0 + m(0.3), max(o0 + m(0.3), o1 - dw - m(0.3)) + 1))
                rows = slice(r_hi, r_hi + inner) if side == "low" else slice(r_lo - inner, r_lo)
                occ[rows, d0:d0 + dw] = 0
                if k + 1 < len(offices) and rng.random() < 1.0 / 3.0:
                    dw2 = m(float(rng.uniform(lo_d, hi_d)))
                    far = (r_lo + m(0.4), r_hi - dw2 - m(0.4))
                    if far[1] > far[0]:
                        e0 = int(rng.integers(far[0], far[1] + 1))
                        occ[e0:e0 + dw2, o1:o1 + inner] = 0
                # desk against the back wall, cabinet in the back corner away from the door
                back = slice(r_lo, r_lo + m(0.7)) if side == "low" else slice(r_hi - m(0.7), r_hi)
                desk0 = (o0 + o1 - m(1.4)) // 2
                occ[back, desk0:desk0 + m(1.4)] = 1
                cab_rows = (slice(r_lo, r_lo + m(0.8)) if side == "low"
                            else slice(r_hi - m(0.8), r_hi))
                cab_cols = (slice(o1 - m(0.4), o1) if d0 - o0 < o1 - (d0 + dw)
                            else slice(o0, o0 + m(0.4)))
                if o1 - o0 > m(1.4) + 2 * m(0.4) + m(1.0):
                    occ[cab_rows, cab_cols] = 1
    grid = GridMap(occ, None, None, cs, f"floor{w}x{h}")
    # the query: a double sweep over the cells the robot's centre may occupy
    # a cell centre's distance to the nearest obstacle square is at least the distance
    # between the two centres minus half the square's diagonal
    edt = distance_transform_edt(occ == 0)
    ok = edt - 0.5 * np.sqrt(2.0) > clearance_m / cs
    in_office = office_id > 0
    feasible = np.where(ok, 0, 1).astype(np.int8)

    def farthest_office(src: tuple[int, int]) -> tuple[int, int]:
        field = geodesic_distance_field(feasible, GridMap.cell_center(*src))
        fin = np.where(np.isfinite(field) & in_office, field, -1.0)
        if fin.max() < 0:
            raise ValueError("no office of the floor plan is reachable at this clearance")
        far = np.unravel_index(int(np.argmax(fin)), fin.shape)
        # that office's most open cell (the first in row-major order among equals)
        room = np.where((office_id == office_id[far]) & np.isfinite(field), edt, -1.0)
        best = np.unravel_index(int(np.argmax(room)), room.shape)
        return int(best[0]), int(best[1])

    a = farthest_office(((corridors[0][0] + corridors[0][1]) // 2, outer + corr // 2))
    b = farthest_office(a)
    return grid.replace(start=GridMap.cell_center(*a), goal=GridMap.cell_center(*b))


#: the generators of the generated tasks (``floor_plan``, building-sized, is not one of them)
GENERATORS = {"blocks": random_blocks, "rooms": rooms, "maze": maze, "ward": ward}
