"""``grid-optimal``: the exact shortest valid path through free cell centres.

References
----------
* Lozano-Perez & Wesley (1979). Visibility graphs for collision-free paths.
* Paper Sec. 2.1: waypoints at free cell centres, path length = Eq. 2.

``grid-optimal``  the exact shortest valid path through free cell centres (+ start and goal):
    Dijkstra over the visibility graph of those nodes (complete graph, edge iff the segment
    is collision-free, weight = Euclidean length). Exactness: every valid path through the
    nodes is a walk in this graph with the same length (Eq. 2), and conversely every walk is a
    valid path, so the graph's shortest path is the shortest valid path. The only pruning is
    that segments between centres of different 4-connected free components are not tested
    (marked blocked). Argument: at clearance 0 the free set is the plane minus the closed
    obstacle squares; a continuous curve in it that leaves a free cell enters a neighbour
    either through the open interior of a shared edge (the two cells are 4-adjacent and free)
    or through a corner point, which lies in all four closed squares around it, so all four
    are free and 4-connected. Hence a collision-free segment never joins two components; a
    larger clearance only removes free space. The search itself (:func:`optimal_path`) is an
    A* over that graph restricted to a band of nodes that can lie on an optimal path, with
    edges tested lazily and whole buckets of nodes skipped when a wall hides them (no K x K
    matrix; the exactness argument is in its docstring). The
    first version's dense Dijkstra over the all-pairs matrix is kept as
    :func:`optimal_path_all_pairs`, the reference the tests compare with on small maps.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agents.base import NoPathError, crossable_cells, register
from agents.planners.grid_search import (
    OCTILE_RATIO,
    SQRT2,
    GridGraph,
    _GridPlanner,
    _not_reachable,
    _pop,
    _push,
    csr_search,
)
from agents.planners.visibility import (
    dedupe,
    dense_dijkstra,
    drop_collinear,
    get_visibility,
    segment_free_in,
)
from disinfect_env.geometry import BoxIndex
from disinfect_env.geometry import seg_blocker_idx_nb as _seg_blocker_idx
from disinfect_env.geometry import seg_box_distance_nb as _seg_box_distance
from disinfect_env.geometry import segments_free_idx_nb as _segments_free_idx
from disinfect_env.maps import GridMap, Point
from disinfect_env.metrics import path_length

#: the 16-neighbour metric's largest length / Euclidean length: its moves (1, 0), (2, 1),
#: (1, 1), ... are at most atan(1/2) = 26.57 degrees apart, so 1 / cos(atan(1/2) / 2)
R16 = 1.0 / math.cos(math.atan(0.5) / 2.0)
_KNIGHT = math.sqrt(5.0)


@njit(cache=True)
def _grid_distances(free, init, knight):  # pragma: no cover - numba
    """(H, W) multi-source Dijkstra over the cells where ``free``: sources are the finite
    entries of ``init`` on free cells (their initial distances), moves the 8 king moves (1,
    sqrt 2) and, with ``knight``, the 8 knight moves (sqrt 5), between free cells, nothing in
    between checked (corner cutting: a relaxation, for lower bounds only)."""
    h, w = free.shape
    dist = np.where(free, init, np.inf)
    hf = np.empty(1 << 16)
    hg = np.empty(1 << 16)
    hu = np.empty(1 << 16, dtype=np.int64)
    size = 0
    for r in range(h):
        for c in range(w):
            if np.isfinite(dist[r, c]):
                if size == hf.shape[0]:
                    hf = np.concatenate((hf, np.empty(size)))
                    hg = np.concatenate((hg, np.empty(size)))
                    hu = np.concatenate((hu, np.empty(size, dtype=np.int64)))
                size = _push(hf, hg, hu, size, dist[r, c], dist[r, c], r * w + c)
    drs = np.array([-1, -1, -1, 0, 0, 1, 1, 1, -2, -2, -1, -1, 1, 1, 2, 2])
    dcs = np.array([-1, 0, 1, -1, 1, -1, 0, 1, -1, 1, -2, 2, -2, 2, -1, 1])
    moves = 16 if knight else 8
    while size > 0:
        du = hf[0]
        u = hu[0]
        size = _pop(hf, hg, hu, size)
        r = u // w
        c = u - r * w
        if du > dist[r, c]:
            continue
        for k in range(moves):
            r2 = r + drs[k]
            c2 = c + dcs[k]
            if r2 < 0 or r2 >= h or c2 < 0 or c2 >= w or not free[r2, c2]:
                continue
            step = 1.0 if k in (1, 3, 4, 6) else (SQRT2 if k < 8 else _KNIGHT)
            nv = du + step
            if nv < dist[r2, c2]:
                dist[r2, c2] = nv
                if size == hf.shape[0]:
                    hf = np.concatenate((hf, np.empty(size)))
                    hg = np.concatenate((hg, np.empty(size)))
                    hu = np.concatenate((hu, np.empty(size, dtype=np.int64)))
                size = _push(hf, hg, hu, size, nv, nv, r2 * w + c2)
    return dist


#: the A*'s buckets: BUCKET_CELLS x BUCKET_CELLS cells, BUCKET_GROUP x BUCKET_GROUP buckets to
#: a super-bucket (chosen on the 40 m generated floor plan at 0.1 and 0.05 m: 3/6 was faster
#: than 2/4, 2/8, 4/4 and 4/8; any choice gives the same labels, see :func:`_vis_astar`)
BUCKET_CELLS = 3
BUCKET_GROUP = 6


#: at clearance 0 a wall hides a bucket when the segments to its corners pass this deep
#: inside the wall (world units): far beyond rounding, so every segment into the bucket
#: crosses the wall's interior and the segment kernel's slab test reports it
SHADOW_DEPTH = 1e-6


@njit(cache=True)
def _shadowed(ux, uy, bx, b, boxes, lim, depth):  # pragma: no cover - numba
    """Whether the segment from (ux, uy) to each corner of the rectangle bx (x0, y0, x1, y1)
    passes within ``lim`` of box b, or for ``lim <= 0`` meets box b shrunk by ``depth`` on
    every side (then every segment from u into the rectangle does: see :func:`_vis_astar`;
    a box that shrinks to nothing hides nothing)."""
    x0 = bx[0]
    y0 = bx[1]
    x1 = bx[2]
    y1 = bx[3]
    e = 0.0
    if lim <= 0.0:
        e = depth
        lim = 0.0
    b0 = boxes[b, 0] + e
    b1 = boxes[b, 1] + e
    b2 = boxes[b, 2] - e
    b3 = boxes[b, 3] - e
    if not (b0 <= b2 and b1 <= b3):
        return False
    return (_seg_box_distance(ux, uy, x0, y0, b0, b1, b2, b3) <= lim
            and _seg_box_distance(ux, uy, x1, y1, b0, b1, b2, b3) <= lim
            and _seg_box_distance(ux, uy, x1, y0, b0, b1, b2, b3) <= lim
            and _seg_box_distance(ux, uy, x0, y1, b0, b1, b2, b3) <= lim)


@njit(cache=True)
def _rect_distance(ux, uy, bx):  # pragma: no cover - numba
    dx = max(bx[0] - ux, 0.0, ux - bx[2])
    dy = max(bx[1] - uy, 0.0, uy - bx[3])
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _group_max_min(ptr, hi, lo):  # pragma: no cover - numba
    """Per group g (members ptr[g]:ptr[g + 1]): the max of ``hi`` and the min of ``lo``
    over its members (-inf and inf for an empty group)."""
    n = ptr.shape[0] - 1
    top = np.full(n, -np.inf)
    bot = np.full(n, np.inf)
    for g in range(n):
        for k in range(ptr[g], ptr[g + 1]):
            top[g] = max(top[g], hi[k])
            bot[g] = min(bot[g], lo[k])
    return top, bot


@njit(cache=True)
def _vis_astar(px, py, h, ub, s, t, bound, sptr, bptr, sbox, bbox, boxes, ptr, items, params,
               clearance, prune, depth):  # pragma: no cover - numba
    """A* over the visibility graph of the points (px, py) (node s = start, t = goal), edges
    tested lazily; returns (g_t, parent, expanded, los_tests, scanned).

    The nodes come in buckets (node range bptr[b]:bptr[b + 1], bounding box bbox[b]) grouped
    into super-buckets (bucket range sptr[q]:sptr[q + 1], box sbox[q]). Expanding u relaxes
    v by the segment u -> v only if nv = g(u) + |uv| < min(g(v), ub(v)) (ub(v): the length of
    some valid path to v, >= the optimal distance d(s, v)), nv + h(v) <= bound, and the
    segment is free; everything else leaves the labels as they are. With ``prune`` whole
    (super-)buckets are skipped when one of three facts shows that no v in them passes:

    * cap: every v in the box has nv >= g(u) + dist(u, box) > cap >= min(g(v), ub(v)) for the
      box's ``cap``, an upper bound on that minimum over its open nodes (recomputed exactly
      whenever the box is scanned; between scans its nodes' labels only fall, since a label
      changes only while its bucket is scanned);
    * bound: g(u) + dist(u, box) + min h over the box > bound;
    * shadow: the segments from u to the box's four corners all pass within
      lim = clearance - 1e-9 of one obstacle box B. The points p for which segment u -> p
      meets the convex set K = B grown by lim are {u + s (k - u) : k in K, s >= 1}, a convex
      set (a convex combination of two such points is again one, with k a convex
      combination of the two k's); it holds the four corners, hence the whole box, so every
      segment from u into the box passes within lim < clearance of B and is blocked: the
      segment kernel's distances are exact to ~1e-16 of the coordinates, far inside the 1e-9
      margin, and the box index lists B for every segment within clearance + 1e-6 of it.
      At a clearance of 1e-9 or less (lim <= 0) the same argument runs with K = B shrunk
      by ``depth`` (SHADOW_DEPTH = 1e-6) on every side: the corner segments meet K (the slab test's
      verdict, wrong at most within ~1e-12 of K), so every segment into the box crosses B
      at a depth of about 1e-6, where the slab test of the edge check finds it (distance 0,
      blocked at any clearance >= 0).
    Which B: the box that last blocked a test into this (super-)bucket, and the box that last
    blocked a test during this expansion. A bucket's shadow test comes after a branch-free
    first pass over its nodes (its exact cap, and the nodes that pass a cheap reject) and
    only if some node passed: for a few nodes the pass costs less than the test. The same
    two boxes are tried per node before the full segment test (the same box kernel, so the
    same verdict). Pruning therefore changes
    no label: the search relaxes exactly the edges the unpruned one does, and returns the
    same g_t. ``prune=False`` is that unpruned search, kept for the tests.
    """
    n = px.shape[0]
    nb = bptr.shape[0] - 1
    ns = sptr.shape[0] - 1
    lim = clearance - 1e-9
    blocker = np.full(n, -1, dtype=np.int64)
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    bcap, bminh = _group_max_min(bptr, ub, h)  # a bucket's over its nodes
    scap, sminh = _group_max_min(sptr, bcap, bminh)  # a super-bucket's over its buckets
    bblock = np.full(nb, -1, dtype=np.int64)
    sblock = np.full(ns, -1, dtype=np.int64)
    # min(g(v), ub(v)) per node, -inf once closed; the candidates of one bucket
    cap_v = ub.copy()
    widest = 1
    for b in range(nb):
        widest = max(widest, bptr[b + 1] - bptr[b])
    cand = np.empty(widest, dtype=np.int64)
    cap = 1 << 16
    hf = np.empty(cap)
    hg = np.empty(cap)
    hu = np.empty(cap, dtype=np.int64)
    g[s] = 0.0
    cap_v[s] = 0.0
    size = _push(hf, hg, hu, 0, h[s], 0.0, s)
    expanded = 0
    tests = 0
    scanned = 0
    while size > 0:
        gu = hg[0]
        u = hu[0]
        size = _pop(hf, hg, hu, size)
        if closed[u] or gu > g[u]:
            continue
        if u == t:
            return gu, parent, expanded, tests, scanned
        closed[u] = True
        cap_v[u] = -np.inf
        expanded += 1
        ux = px[u]
        uy = py[u]
        last = -1
        for q in range(ns):
            if prune:
                dq = gu + _rect_distance(ux, uy, sbox[q])
                if dq > scap[q] or dq + sminh[q] > bound:
                    continue
                c = sblock[q]
                if c >= 0 and _shadowed(ux, uy, sbox[q], c, boxes, lim, depth):
                    continue
                if last >= 0 and last != c and _shadowed(ux, uy, sbox[q], last, boxes, lim, depth):
                    sblock[q] = last
                    continue
            scm = -np.inf
            for b in range(sptr[q], sptr[q + 1]):
                if prune:
                    db = gu + _rect_distance(ux, uy, bbox[b])
                    if db > bcap[b] or db + bminh[b] > bound:
                        scm = max(scm, bcap[b])
                        continue
                # first pass, without branches: the bucket's cap and the nodes that pass the
                # cheap reject (|uv| >= cap(v) - g(u) beyond any rounding: cap <= g(u) gives
                # nv >= g(u) >= cap exactly, else a slack of 1e-9 (1 + cap); a closed node's
                # cap is -inf, so it never passes)
                cm = -np.inf
                cnt = 0
                for v in range(bptr[b], bptr[b + 1]):
                    cv = cap_v[v]
                    cm = max(cm, cv)
                    dx = px[v] - ux
                    dy = py[v] - uy
                    d2 = dx * dx + dy * dy
                    room = cv - gu
                    r2 = room + 1e-9 * (1.0 + abs(cv))
                    cand[cnt] = v
                    cnt += (room > 0.0) & (d2 <= r2 * r2)
                scanned += bptr[b + 1] - bptr[b]
                bcap[b] = cm
                scm = max(scm, cm)
                if cnt == 0:
                    continue
                if prune:  # a wall that hides the whole bucket (cheaper than its tests)
                    c = bblock[b]
                    if c >= 0 and _shadowed(ux, uy, bbox[b], c, boxes, lim, depth):
                        continue
                    if last >= 0 and last != c and _shadowed(ux, uy, bbox[b], last, boxes,
                                                             lim, depth):
                        bblock[b] = last
                        continue
                for j in range(cnt):
                    v = cand[j]
                    cv = cap_v[v]
                    vx = px[v]
                    vy = py[v]
                    dx = vx - ux
                    dy = vy - uy
                    nv = gu + math.sqrt(dx * dx + dy * dy)
                    if nv < cv and nv + h[v] <= bound:
                        c = blocker[v]
                        free = True
                        if c >= 0 and _seg_box_distance(ux, uy, vx, vy, boxes[c, 0], boxes[c, 1],
                                                        boxes[c, 2], boxes[c, 3]) <= clearance:
                            free = False
                        elif last >= 0 and last != c and _seg_box_distance(
                                ux, uy, vx, vy, boxes[last, 0], boxes[last, 1], boxes[last, 2],
                                boxes[last, 3]) <= clearance:
                            blocker[v] = last
                            free = False
                        if free:
                            tests += 1
                            c = _seg_blocker_idx(ux, uy, vx, vy, boxes, ptr, items, params,
                                                 clearance)
                            blocker[v] = c
                            if c >= 0:
                                bblock[b] = c
                                last = c
                            else:
                                g[v] = nv
                                cap_v[v] = nv
                                parent[v] = u
                                if size == hf.shape[0]:
                                    hf = np.concatenate((hf, np.empty(size)))
                                    hg = np.concatenate((hg, np.empty(size)))
                                    hu = np.concatenate((hu, np.empty(size, dtype=np.int64)))
                                size = _push(hf, hg, hu, size, nv + h[v], nv, v)
            scap[q] = scm
            if last >= 0:
                sblock[q] = last
    return np.inf, parent, expanded, tests, scanned


def _buckets(rows: np.ndarray, cols: np.ndarray, px: np.ndarray, py: np.ndarray,
             size: int, group: int):
    """Order nodes by bucket (size x size cells) within super-bucket (size * group cells):
    returns (order, sptr, bptr, sbox, bbox) with the boxes spanning the nodes' points."""
    n = len(rows)
    span = int(cols.max()) + 1 if n else 1
    sk = (rows // (size * group)) * span + cols // (size * group)
    bk = (rows // size) * span + cols // size
    order = np.lexsort((np.arange(n), bk, sk))
    bks = bk[order]
    first = np.ones(n, dtype=bool)
    first[1:] = bks[1:] != bks[:-1]
    bstart = np.flatnonzero(first)
    bptr = np.append(bstart, n).astype(np.int64)
    bsk = sk[order][bstart]
    sfirst = np.ones(len(bstart), dtype=bool)
    sfirst[1:] = bsk[1:] != bsk[:-1]
    sptr = np.append(np.flatnonzero(sfirst), len(bstart)).astype(np.int64)
    x, y = px[order], py[order]
    bbox = np.column_stack([np.minimum.reduceat(x, bstart), np.minimum.reduceat(y, bstart),
                            np.maximum.reduceat(x, bstart), np.maximum.reduceat(y, bstart)])
    ss = sptr[:-1]
    sbox = np.column_stack([np.minimum.reduceat(bbox[:, 0], ss),
                            np.minimum.reduceat(bbox[:, 1], ss),
                            np.maximum.reduceat(bbox[:, 2], ss),
                            np.maximum.reduceat(bbox[:, 3], ss)])
    return order, sptr, bptr, np.ascontiguousarray(sbox), np.ascontiguousarray(bbox)


def _single_source(shape: tuple[int, int], r: int, c: int) -> np.ndarray:
    init = np.full(shape, np.inf)
    init[r, c] = 0.0
    return init


def endpoint_bound(grid: GridMap, free: np.ndarray, point: Point, index: BoxIndex,
                   clearance: float, to_point: bool = True) -> np.ndarray:
    """(H, W) lower bounds on the length of a valid path through centres between each cell's
    centre and ``point`` (inf where none can exist): ``lb`` of :func:`optimal_path`, step 2,
    without the Euclidean term. ``free``: the crossable cells. ``to_point``: the path ends
    at the point (the goal: its last segment is tested centre -> point), else it starts there
    (the start: point -> centre). The direction matters: the segment kernel's distance can
    differ in the last bit between a -> b and b -> a, and the sources must be exactly the
    centres whose edge the search finds free."""
    pr, pc = grid.cell_of(point)
    px, py = float(point[0]), float(point[1])
    d8 = _grid_distances(free, _single_source(free.shape, pr, pc), False)
    rc = np.argwhere(np.isfinite(d8) & free)
    cx = rc[:, 1] + 0.5
    cy = rc[:, 0] + 0.5
    euclid = np.hypot(cx - px, cy - py)
    # necessary for a free segment from the centre to the point (step 2's chain argument)
    near = d8[rc[:, 0], rc[:, 1]] <= (OCTILE_RATIO * (euclid + SQRT2 / 2.0) + SQRT2) * (
        1.0 + 1e-9) + 1e-9
    rc, cx, cy, euclid = rc[near], cx[near], cy[near], euclid[near]
    n = len(rc)
    centres = np.column_stack([cx, cy])
    ends = np.tile(np.array([[px, py]]), (n, 1))
    a, b = (centres, ends) if to_point else (ends, centres)
    sees = (_segments_free_idx(a, b, *index.arrays, float(clearance)) if n
            else np.zeros(0, dtype=bool))
    init = np.full(grid.shape, np.inf)
    init[rc[sees, 0], rc[sees, 1]] = R16 * euclid[sees]
    return _grid_distances(free, init, True) / R16


def optimal_path(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0, prune: bool = True,
    shadow_depth: float = SHADOW_DEPTH,
) -> tuple[np.ndarray, float]:
    """Exact shortest valid path through free cell centres + start + goal, and its length.

    Method (no K x K matrix; see the module docstring for the graph): A* over the visibility
    graph restricted to a band of candidate nodes, with lazily tested edges.

    1. Upper bound U: the 8-connected Dijkstra path shortcut greedily by line of sight (a
       valid path through centres, so U >= L*, the optimum).
    2. Lower bounds (:func:`endpoint_bound`), over the crossable cells
       (:func:`agents.base.crossable_cells`: the free cells whose centre is farther than the
       clearance from every obstacle cell's centre; no valid point lies in the closed square
       of any other cell). Take a free segment between two centres, cell offset (a, b),
       say a >= b >= 0. Bresenham's cells of that offset (per column the cell whose centre
       is nearest the line, the lower one on a tie: a rounding r(y) with
       r(y + 1) = r(y) + 1) hold a point of the segment each (the line at that column's
       centre lies in the cell's closed square), so they are crossable; their steps are
       (1, 0) and (1, 1). With b <= a / 2 the (1, 1) steps are isolated (two in a row would
       need r(y + 2b / a) = r(y) + 2 with 2b / a <= 1) and no more than the (1, 0) steps, so
       each can be paired with an adjacent (1, 0) step (Hall's condition holds block by
       block: a run of d diagonal steps with single straight steps between has d + 1
       straight neighbours, or d at one end of the line, and a run spanning the whole line
       would have more diagonals than straights); with b >= a / 2 the roles swap. Each pair
       is a knight move (2, 1) between two crossable cells, so the 16-neighbour graph (king
       moves 1 and sqrt 2, knight moves sqrt 5, between crossable cells, nothing between
       them checked: a relaxation) joins the two cells with length (a - 2b) + b sqrt 5
       (resp. (2b - a) sqrt 2 + (a - b) sqrt 5), the 16-direction norm of (a, b), at most
       R16 = 1 / cos(atan(1/2) / 2) = 1.0275 times the segment's length.
       The last segment of a path to the goal ends at the goal, not at a centre: take as
       sources the crossable centres w whose segment w -> goal the segment kernel finds free
       (the search's own edge test, in the search's direction: start -> w on the start's
       side) with initial distance R16 |w goal|. Only centres passing a cheap necessary
       test are tried: the segment from w to the goal meets each column centre between them
       (say |dx| >= |dy|) in a crossable cell, one row at most apart from the last, so the
       8-connected distance over crossable cells from w's cell to the last such cell is at
       most its octile length, <= OCTILE_RATIO (|w goal| + sqrt 2 / 2), and one king step
       (<= sqrt 2) reaches the goal's own cell (crossable, as the goal is valid). Then for
       every valid path v -> ... -> w -> goal through centres
       lb_t(v) = max(|v goal|, d16(v) / R16) <= its length, d16 the multi-source
       16-neighbour distance; lb_t is consistent on every edge of the graph below (on an
       edge u -> v, d16(u) <= R16 |uv| + d16(v); on an edge w -> goal, w is a source). lb_s
       likewise from the start. Rounding: d16 sums k moves with a relative error of about
       k * 1e-16, far below the 1e-12 that h is lowered by (below) on maps of up to ~1e4
       cells a side. (The 8-neighbour bound of the first version, d8 / 1.0824, is up to
       8 % short along a corridor; this one at most 2.7 %: on the 40 m floor plan at 0.05 m
       it keeps 37k candidate nodes instead of 86k.)
    3. A node v can lie on an optimal path only if lb_s(v) + lb_t(v) <= L* <= U: the others
       are dropped, and so are nodes of other 4-connected components (module docstring).
    4. A* with the consistent heuristic lb_t from the start: an edge u -> v is tested (line of
       sight under the geometry rule) only if it would lower v's label, if
       g(u) + |uv| + lb_t(v) <= U (a route failing that bound is longer than U >= L*) and if
       g(u) + |uv| <= ub(v), the 8-connected grid distance of v from the start (the length of
       a valid path through centres, so >= the optimal distance d(s, v)). Every prefix of an
       optimal path is optimal, so its relaxations (g = d(s, v) <= ub(v)) are never skipped;
       with a consistent heuristic the goal's label is final when it is popped: that is L*.
       The candidates are kept in buckets of cells that an expansion skips whole when no
       node in them could pass those tests or every segment into them is blocked by one
       wall (:func:`_vis_astar`: the same relaxations as without the buckets, ``prune=False``;
       on the 40 m floor plan at 0.1 m the search looks at a quarter of the nodes).

    The bounds are loosened by a relative 1e-9 against rounding. ``shadow_depth``: how deep
    inside a wall the corner segments must pass for the shadow skip at clearance 0
    (:data:`SHADOW_DEPTH`; ``math.inf`` turns that skip off, for the tests). Raises
    NoPathError if no path exists.
    """
    if not (shadow_depth >= SHADOW_DEPTH):  # a shallower depth would not be sound
        raise ValueError(f"shadow_depth must be >= {SHADOW_DEPTH:g} (or inf), "
                         f"got {shadow_depth!r}")
    if _not_reachable(grid, start, goal):
        raise NoPathError("start and goal lie in different free regions")
    start = (float(start[0]), float(start[1]))
    goal = (float(goal[0]), float(goal[1]))
    graph = GridGraph(grid, start, goal, clearance)
    index = graph.index
    _, parent8, _, dist8 = csr_search(graph.ptr, graph.nbr, graph.wt, np.zeros(graph.n),
                                      graph.s, -1)
    g8 = float(dist8[graph.t])
    if np.isfinite(g8):
        nodes = [graph.t]
        while parent8[nodes[-1]] != -1:
            nodes.append(int(parent8[nodes[-1]]))
        upper = path_length(_shortcut(graph.points(nodes[::-1]), index, clearance))
    else:
        upper = math.inf  # the grid misses a path the visibility graph may still have
    # the relaxed distances run over the cells a valid path can cross only
    free = crossable_cells(grid, clearance)
    lab = grid.components()
    sr, sc = grid.cell_of(start)
    tr, tc = grid.cell_of(goal)
    cells = graph.cells
    cen = graph.centers
    f_s = endpoint_bound(grid, free, start, index, clearance, to_point=False)
    f_t = endpoint_bound(grid, free, goal, index, clearance, to_point=True)
    lb_s = np.maximum(np.hypot(cen[:, 0] - start[0], cen[:, 1] - start[1]),
                      f_s[cells[:, 0], cells[:, 1]])
    lb_t = np.maximum(np.hypot(cen[:, 0] - goal[0], cen[:, 1] - goal[1]),
                      f_t[cells[:, 0], cells[:, 1]])
    bound = upper * (1.0 + 1e-9) + 1e-9
    keep = ((lab[cells[:, 0], cells[:, 1]] == lab[sr, sc]) & (lb_s + lb_t <= bound)
            & np.isfinite(lb_s) & np.isfinite(lb_t))
    band = np.flatnonzero(keep)
    px = np.concatenate([[start[0]], cen[band, 0], [goal[0]]])
    py = np.concatenate([[start[1]], cen[band, 1], [goal[1]]])
    h = np.maximum(np.concatenate([[0.0], lb_t[band], [0.0]]) * (1.0 - 1e-12), 0.0)
    ub = np.concatenate([[0.0], dist8[band], [upper]]) * (1.0 + 1e-9) + 1e-9
    n = len(px)
    rows = np.concatenate([[sr], cells[band, 0], [tr]]).astype(np.int64)
    cols = np.concatenate([[sc], cells[band, 1], [tc]]).astype(np.int64)
    order, sptr, bptr, sbox, bbox = _buckets(rows, cols, px, py, BUCKET_CELLS, BUCKET_GROUP)
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(n)
    px, py, h, ub = (np.ascontiguousarray(a[order]) for a in (px, py, h, ub))
    length, parent, expanded, tests, scanned = _vis_astar(
        px, py, h, ub, int(pos[0]), int(pos[n - 1]), bound, sptr, bptr, sbox, bbox,
        *index.arrays, float(clearance), bool(prune), float(shadow_depth))
    if not np.isfinite(length):
        raise NoPathError(f"no collision-free path at clearance {clearance:g}")
    seq = [int(pos[n - 1])]
    while seq[-1] != pos[0]:
        seq.append(int(parent[seq[-1]]))
    seq.reverse()
    pts = np.column_stack([px[seq], py[seq]])
    pts[0] = start
    pts[-1] = goal
    info = {"band": int(len(band)), "expanded": int(expanded), "los_tests": int(tests),
            "scanned": int(scanned),
            "upper_bound": float(upper), "grid_length": float(g8)}
    optimal_path.last_info = info
    return drop_collinear(dedupe(pts), index.boxes, clearance), float(length)


def _shortcut(points: np.ndarray, index: BoxIndex, clearance: float) -> np.ndarray:
    """Greedy line-of-sight shortcutting (farthest visible later point); valid if the input
    is, and its vertices are a subset of the input's."""
    pts = np.asarray(points, dtype=float)
    out = [pts[0]]
    i, last = 0, len(pts) - 1
    while i < last:
        j = last
        while j > i + 1 and not segment_free_in(index, pts[i], pts[j], clearance):
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)


def optimal_path_all_pairs(
    grid: GridMap, start: Point, goal: Point, clearance: float = 0.0
) -> tuple[np.ndarray, float]:
    """Reference optimum (the first version's method; small maps only): dense Dijkstra over
    the all-pairs line-of-sight matrix of :class:`VisibilityCache` (O(K^2) memory and time).
    """
    if _not_reachable(grid, start, goal):
        raise NoPathError("start and goal lie in different free regions")
    vis = get_visibility(grid, clearance)
    los_s, los_t, st = vis.query(start, goal)
    c = vis.centers
    k = vis.n
    pts = np.vstack([c, [start], [goal]])
    w = np.full((k + 2, k + 2), np.inf)
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    link = np.zeros((k + 2, k + 2), dtype=bool)
    link[:k, :k] = vis.los
    np.fill_diagonal(link, False)
    link[k, :k] = los_s
    link[:k, k + 1] = los_t
    link[k, k + 1] = st
    w[link] = d[link]
    dist = np.empty(k + 2)
    parent = np.empty(k + 2, dtype=np.int64)
    done = np.empty(k + 2, dtype=np.bool_)
    dense_dijkstra(w, k, k + 1, -1, dist, parent, done)
    length = dist[k + 1]
    if not np.isfinite(length):
        raise NoPathError(f"no collision-free path at clearance {clearance:g}")
    nodes = [k + 1]
    while nodes[-1] != k:
        nodes.append(int(parent[nodes[-1]]))
    nodes.reverse()
    out = np.array([start] + [tuple(c[u]) for u in nodes[1:-1]] + [goal], dtype=float)
    return drop_collinear(dedupe(out), vis.boxes, clearance), float(length)


@register("grid-optimal")
class GridOptimalPlanner(_GridPlanner):
    """Exact optimum over free cell centres + start, goal (:func:`optimal_path`)."""

    def _plan(self, grid, start, goal, rng):
        pts, length = optimal_path(grid, start, goal, self.clearance)
        return pts, {"graph_length": length, **optimal_path.last_info}

