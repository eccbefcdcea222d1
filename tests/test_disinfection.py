"""UV-C dose model (disinfect_env/disinfection/) against closed forms and hand-computed cases.

Ground truth: the line integral of a point lamp passing a long wall, H = P / (2 pi v d);
hand-computed irradiance P cos / (4 pi d^2); target sets drawn by hand; grazing geometry with
exactly representable coordinates; and the numpy reference (unit squares +
geometry.segment_distances) for the numba kernel on random maps.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import disinfect_env.disinfection.kernels as kernels
import disinfect_env.disinfection.occlusion as occlusion
from disinfect_env.disinfection import DoseModel, SprayConfig, UVConfig, edge_targets
from disinfect_env.maps import GridMap, builtin_maps, random_blocks

P = 150.0
BACKENDS = ["numba", "sweep", "numpy"]  # see make_model


def grid_with(cells: list[tuple[int, int]], h: int = 12, w: int = 12, cell_size: float = 1.0):
    occ = np.zeros((h, w), dtype=np.int8)
    for r, c in cells:
        occ[r, c] = 1
    return GridMap.from_array(occ, cell_size=cell_size)


OCCLUSION_MODES = {
    # the kernel's two exact occlusion paths: per-cell candidate lists (with and without
    # the shadow cull), the column sweep over the grid, and a memory budget so small that
    # most cells fall back to the sweep; lists per block of 2 x 2 and 3 x 3 cells (the
    # block of a fine map, _Geometry.BLOCK_M)
    "lists": {},
    "block2": {"block": 2},
    "block3": {"block": 3},
    "no-cull": {"shadow_cull": False},
    "sweep": {"lists": False},
    "budget": {"MEMORY_BYTES": 1000},
}


def fast_model(mode: str, grid: GridMap, *args) -> DoseModel:
    """A numba model with its own (uncached) geometry set up for ``mode``."""
    model = DoseModel(grid, *args)
    settings = dict(OCCLUSION_MODES[mode])
    model._geo = occlusion._Geometry(grid, block=settings.pop("block", None))
    for name, value in settings.items():
        setattr(model._geo, name, value)
    return model


def make_model(grid: GridMap, backend: str, **kwargs) -> DoseModel:
    """backend: "numba" (candidate lists), "sweep" (numba, column sweep only) or "numpy"."""
    if backend == "sweep":
        return fast_model("sweep", grid, kwargs.get("uv", UVConfig()))
    return DoseModel(grid, backend=backend, **kwargs)


def target_index(model: DoseModel, point, normal) -> int:
    hit = np.flatnonzero(
        np.all(model.targets == np.asarray(point, float), axis=1)
        & np.all(model.normals == np.asarray(normal, float), axis=1)
    )
    assert len(hit) == 1, f"no unique target at {point} with normal {normal}"
    return int(hit[0])


def brute_targets(occ: np.ndarray) -> set[tuple[float, float, float, float]]:
    """Targets by direct enumeration (independent of edge_targets' vectorisation)."""
    h, w = occ.shape
    out = set()
    for r in range(h):
        for c in range(w):
            if not occ[r, c]:
                continue
            for dr, dc, mx, my in ((0, -1, c, r + 0.5), (0, 1, c + 1, r + 0.5),
                                   (-1, 0, c + 0.5, r), (1, 0, c + 0.5, r + 1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and not occ[rr, cc]:
                    out.add((float(mx), float(my), float(dc), float(dr)))
    return out


# ---------------------------------------------------------------- targets
def test_single_cell_has_four_targets_at_edge_midpoints():
    m = DoseModel(grid_with([(5, 7)]))
    assert m.targets.shape == (4, 2) and m.normals.shape == (4, 2)
    assert m.targets.dtype == np.float64
    # documented order within a cell: -x, +x, -y, +y
    np.testing.assert_array_equal(m.targets, [[7, 5.5], [8, 5.5], [7.5, 5], [7.5, 6]])
    np.testing.assert_array_equal(m.normals, [[-1, 0], [1, 0], [0, -1], [0, 1]])
    np.testing.assert_array_equal(m.cells, [[5, 7]] * 4)
    assert m.dose.shape == (4,) and m.deposit.shape == (4,)


def test_shared_edge_of_adjacent_cells_is_not_a_target():
    m = DoseModel(grid_with([(5, 7), (5, 8)]))
    assert len(m.targets) == 6
    assert not np.any(np.all(m.targets == [8.0, 5.5], axis=1))  # the shared edge
    m = DoseModel(grid_with([(5, 7), (6, 7)]))
    assert len(m.targets) == 6
    assert not np.any(np.all(m.targets == [7.5, 6.0], axis=1))


def test_map_border_edges_are_not_targets():
    m = DoseModel(grid_with([(0, 0)], h=4, w=5))
    got = {tuple(t) + tuple(n) for t, n in zip(m.targets, m.normals, strict=True)}
    assert got == {(1.0, 0.5, 1.0, 0.0), (0.5, 1.0, 0.0, 1.0)}
    # a full-width wall has no end faces (they face the outside of the map)
    occ = np.zeros((3, 6), dtype=np.int8)
    occ[1, :] = 1
    m = DoseModel(GridMap.from_array(occ))
    assert len(m.targets) == 12 and set(np.abs(m.normals[:, 0])) == {0.0}


def test_targets_match_brute_force_on_random_maps():
    rng = np.random.default_rng(3)
    for _ in range(20):
        shape = tuple(int(v) for v in rng.integers(1, 15, size=2))
        occ = (rng.random(shape) < rng.uniform(0.1, 0.7)).astype(np.int8)
        mid, nrm, cells = edge_targets(occ)
        got = [tuple(a) + tuple(b) for a, b in zip(mid, nrm, strict=True)]
        assert len(got) == len(set(got))
        assert set(got) == brute_targets(occ)
        # each target lies on its cell's boundary, its normal pointing out of the cell
        centre = cells[:, ::-1] + 0.5
        np.testing.assert_array_equal(mid - centre, 0.5 * nrm)


def test_empty_map_has_no_targets():
    m = DoseModel(grid_with([]))
    assert m.targets.shape == (0, 2)
    m.accumulate(np.array([[3.0, 3.0]]), 0.1)
    assert m.coverage == 1.0 and m.mean_dose == 0.0


# ---------------------------------------------------------------- irradiance
def test_irradiance_hand_computed():
    # cell (row 5, col 5); +x face midpoint (6, 5.5); lamp at (9, 9.5): u = (3, 4), |u| = 5 cells
    g = grid_with([(5, 5)], cell_size=0.2)
    m = DoseModel(g, UVConfig(power_w=P))
    t = target_index(m, (6.0, 5.5), (1.0, 0.0))
    e = m.irradiance((9.0, 9.5))
    # d = 5 * 0.2 = 1 m, cos = 3/5
    assert e[t] == pytest.approx(P * 0.6 / (4 * math.pi * 1.0), rel=1e-13)
    assert e[t] == pytest.approx(7.161972439135292, rel=1e-13)
    # +y face midpoint (5.5, 6): u = (3.5, 3.5), cos = 1/sqrt(2), d = 3.5 sqrt(2) * 0.2
    ty = target_index(m, (5.5, 6.0), (0.0, 1.0))
    d = 3.5 * math.sqrt(2) * 0.2
    assert e[ty] == pytest.approx(P / math.sqrt(2) / (4 * math.pi * d * d), rel=1e-13)
    # the -x and -y faces face away from the lamp
    assert e[target_index(m, (5.0, 5.5), (-1.0, 0.0))] == 0.0
    assert e[target_index(m, (5.5, 5.0), (0.0, -1.0))] == 0.0


def test_inverse_square_and_distance_floor():
    g = grid_with([(5, 2)], h=12, w=30, cell_size=0.5)
    m = DoseModel(g, UVConfig(power_w=P, min_distance_m=0.05))
    t = target_index(m, (3.0, 5.5), (1.0, 0.0))
    e1 = m.irradiance((5.0, 5.5))[t]  # 2 cells = 1 m straight in front
    e3 = m.irradiance((9.0, 5.5))[t]  # 3 m
    assert e1 == pytest.approx(P / (4 * math.pi), rel=1e-14)
    assert e1 / e3 == pytest.approx(9.0, rel=1e-14)
    # closer than min_distance_m: d is floored (cos = 1 straight in front)
    e_near = m.irradiance((3.02, 5.5))[t]  # 0.01 m
    assert e_near == pytest.approx(P / (4 * math.pi * 0.05**2), rel=1e-14)
    # lamp on the target's own edge line: cos = 0, nothing (and no division by zero)
    assert m.irradiance((3.0, 8.0))[t] == 0.0


def test_target_facing_away_gets_nothing():
    g = grid_with([(5, 5)])
    m = DoseModel(g)
    t = target_index(m, (5.0, 5.5), (-1.0, 0.0))  # -x face
    m.accumulate(np.array([[8.5, 5.5], [9.0, 7.0], [7.0, 1.0]]), 1.0)  # all at x > 6
    assert m.dose[t] == 0.0
    assert m.dose[target_index(m, (6.0, 5.5), (1.0, 0.0))] > 0.0


def test_occluded_target_gets_exactly_nothing():
    lamp = np.array([[2.5, 5.5]])
    target = (10.0, 5.5)  # -x face of cell (5, 10)
    open_m = DoseModel(grid_with([(5, 10)], w=14))
    blocked = DoseModel(grid_with([(5, 10), (4, 6), (5, 6), (6, 6)], w=14))
    t_open = target_index(open_m, target, (-1.0, 0.0))
    t_bl = target_index(blocked, target, (-1.0, 0.0))
    open_m.accumulate(lamp, 10.0)
    blocked.accumulate(lamp, 10.0)
    assert open_m.dose[t_open] > 0.0
    assert blocked.dose[t_bl] == 0.0
    assert blocked.irradiance(lamp[0])[t_bl] == 0.0


# ---------------------------------------------------------------- grazing definitions
@pytest.mark.parametrize("backend", BACKENDS)
def test_grazing_a_corner_blocks(backend):
    # lamp (2, 1.5) -> target (10, 5.5) on the -x face of cell (5, 10): slope 1/2 passes
    # exactly through the point (5, 3), a corner of cell (2, 5) [above it the line is above
    # the cell] and of cell (3, 4) [left of it the line is below the cell].
    lamp, target, n = (2.0, 1.5), (10.0, 5.5), (-1.0, 0.0)
    clear = make_model(grid_with([(5, 10)], w=14), backend)
    assert clear.visible(lamp)[target_index(clear, target, n)]
    for extra in ([(2, 5)], [(3, 4)], [(2, 5), (3, 4)]):
        m = make_model(grid_with([(5, 10), *extra], w=14), backend)
        t = target_index(m, target, n)
        assert not m.visible(lamp)[t], extra
        assert m.irradiance(lamp)[t] == 0.0
        # move the lamp off the shadow boundary by 2^-20: the corner is no longer touched
        side = 1.0 if extra == [(3, 4)] else -1.0  # away from the grazed cell
        assert m.visible((lamp[0], lamp[1] - side * 2.0**-20))[t] == (len(extra) == 1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_grazing_from_a_cell_corner_blocks(backend):
    # lamp (10, 1) is the lower-left corner of its cell (1, 10); the segment to the +x face
    # midpoint (4, 5.5) of cell (5, 3) has direction (-6, 4.5) and passes exactly through the
    # corner (6, 4) of cell (4, 6) (below the line) and of cell (3, 5) (above it). The lamp's
    # cell lies wholly on one side of that line: the per-cell candidate lists must keep a box
    # that merely touches the line.
    lamp, target, n = (10.0, 1.0), (4.0, 5.5), (1.0, 0.0)
    for extra, seen in (([], True), ([(4, 6)], False), ([(3, 5)], False)):
        m = make_model(grid_with([(5, 3), *extra], w=14), backend)
        t = target_index(m, target, n)
        assert bool(m.visible(lamp)[t]) is seen, extra
        m.accumulate(np.array([lamp]), 1.0)
        assert bool(m.dose[t] > 0) is seen


@pytest.mark.parametrize("backend", BACKENDS)
def test_diagonal_gap_blocks_and_own_face_does_not(backend):
    # cells (4, 4) and (5, 5) share only the corner (5, 5); the segment from the lamp
    # (2.5, 7) to the target (7.5, 3) (+y face of cell (2, 7)) passes exactly through that
    # corner, from free cell (5, 4) into free cell (4, 5): zero-width gap, no light.
    m = make_model(grid_with([(4, 4), (5, 5), (2, 7)]), backend)
    t = target_index(m, (7.5, 3.0), (0.0, 1.0))
    lamp = (2.5, 7.0)
    assert not m.visible(lamp)[t]
    free = make_model(grid_with([(2, 7)]), backend)
    tf = target_index(free, (7.5, 3.0), (0.0, 1.0))
    assert free.visible(lamp)[tf]  # the endpoint on its own face is not an occlusion
    assert free.visible((7.5, 3.0 + 2.0**-30))[tf]  # even from just in front of it


@pytest.mark.parametrize("backend", BACKENDS)
def test_lamp_on_or_inside_an_obstacle_sees_nothing(backend):
    m = make_model(grid_with([(5, 5), (5, 8)]), backend)
    assert not m.visible((8.0, 5.5)).any()  # on the -x face of cell (5, 8)
    assert not m.visible((8.5, 5.5)).any()  # inside cell (5, 8)
    assert m.visible((7.5, 5.5)).any()


# ---------------------------------------------------------------- closed form
@pytest.mark.parametrize(
    ("d_m", "v", "cell_size"),
    [(1.0, 0.5, 0.5), (0.6, 0.25, 0.2)],
)
def test_straight_pass_along_long_wall_matches_closed_form(d_m, v, cell_size):
    """H = int P cos / (4 pi r^2) dt with cos = d / r, r^2 = d^2 + (v t)^2 -> P / (2 pi v d)."""
    length = 400
    occ = np.zeros((10, length), dtype=np.int8)
    occ[1, :] = 1  # 1-cell-thick wall, its top face at y = 2
    g = GridMap.from_array(occ, cell_size=cell_size)
    m = DoseModel(g, UVConfig(power_w=P))
    t = target_index(m, (200.5, 2.0), (0.0, 1.0))  # the wall's middle target
    dt = 0.01  # physics step, s
    step = v * dt / cell_size  # world units per physics step
    x = np.arange(0.5, length - 0.5, step)
    pos = np.column_stack([x, np.full_like(x, 2.0 + d_m / cell_size)])
    for chunk in np.array_split(pos, 8):
        m.accumulate(chunk, dt)
    expected = P / (2 * math.pi * v * d_m)
    assert m.dose[t] == pytest.approx(expected, rel=0.01)
    assert m.dose[t] == pytest.approx(expected, rel=1e-3)  # truncation ~ (d / 199)^2 / 2
    # the bottom face faced away the whole time
    assert m.dose[target_index(m, (200.5, 1.0), (0.0, -1.0))] == 0.0


# ---------------------------------------------------------------- coverage
def test_coverage_threshold_is_inclusive_and_exact():
    g = grid_with([(5, 5)])
    probe = DoseModel(g)
    pos = np.array([[8.5, 7.5]])
    probe.accumulate(pos, 0.7)
    t = target_index(probe, (6.0, 5.5), (1.0, 0.0))
    h = float(probe.dose[t])
    assert h > 0
    for target_dose, covered in ((h, True), (float(np.nextafter(h, np.inf)), False)):
        m = DoseModel(g, UVConfig(target_dose=target_dose))
        m.accumulate(pos, 0.7)
        assert m.dose[t] == h
        assert bool(m.covered()[t]) is covered
        n_cov = int(np.count_nonzero(m.dose >= target_dose))
        assert m.coverage == n_cov / 4
    m = DoseModel(g, UVConfig(target_dose=h))
    m.accumulate(pos, 0.7)
    assert m.mean_dose == pytest.approx(float(np.mean(m.dose)), rel=1e-15)
    m.reset()
    assert m.coverage == 0.0 and m.mean_dose == 0.0 and not m.dose.any()


def test_uv_disabled_gives_no_dose():
    m = DoseModel(grid_with([(5, 5)]), UVConfig(enabled=False))
    m.accumulate(np.array([[8.5, 7.5]]), 10.0)
    assert not m.dose.any() and m.coverage == 0.0
    assert not m.irradiance((8.5, 7.5)).any()


def test_one_call_with_k_positions_equals_k_calls():
    g = builtin_maps()["paper20"]
    rng = np.random.default_rng(1)
    pos = g.free_centers()[rng.integers(len(g.free_centers()), size=16)] + rng.uniform(
        -0.3, 0.3, (16, 2)
    )
    a, b = DoseModel(g), DoseModel(g)
    a.accumulate(pos, 1 / 60)
    for p in pos:
        b.accumulate(p[None, :], 1 / 60)
    np.testing.assert_array_equal(a.dose, b.dose)
    assert a.coverage == b.coverage and a.mean_dose == b.mean_dose


def test_pickled_model_keeps_accumulating():
    m = DoseModel(builtin_maps()["paper20"])
    m.accumulate(np.array([[5.5, 5.5], [6.0, 5.5]]), 0.5)
    m2 = pickle.loads(pickle.dumps(m))
    np.testing.assert_array_equal(m2.dose, m.dose)
    m.accumulate(np.array([[9.5, 1.5]]), 2.0)
    m2.accumulate(np.array([[9.5, 1.5]]), 2.0)
    np.testing.assert_array_equal(m2.dose, m.dose)
    assert m2.mean_dose == m.mean_dose and m2.coverage == m.coverage


def test_accumulate_rejects_bad_input_and_keeps_state():
    m = DoseModel(grid_with([(5, 5)]))
    m.accumulate(np.array([[8.5, 7.5]]), 1.0)
    before = m.dose.copy()
    with pytest.raises(ValueError, match="finite"):
        m.accumulate(np.array([[8.5, 7.5], [np.nan, 1.0]]), 1.0)
    with pytest.raises(ValueError, match="shape"):
        m.accumulate(np.zeros((3, 3)), 1.0)
    for dt in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="dt"):
            m.accumulate(np.array([[8.5, 7.5]]), dt)
    with pytest.raises(ValueError, match="position"):
        m.irradiance((1.0, math.inf))
    np.testing.assert_array_equal(m.dose, before)
    with pytest.raises(ValueError):
        m.dose[0] = 1.0  # read-only view: reset() is the way to clear it


# ---------------------------------------------------------------- spray
def wall_grid(cell_size: float = 1.0) -> GridMap:
    occ = np.zeros((10, 21), dtype=np.int8)
    occ[1, :] = 1
    return GridMap.from_array(occ, cell_size=cell_size)


def test_spray_deposits_within_radius_only():
    g = wall_grid()
    spray = SprayConfig(enabled=True, radius_m=5.0, rate=0.5, target_deposit=1.0)
    m = DoseModel(g, UVConfig(enabled=False), spray)
    # lamp 3 above the top face (y = 2), over x = 10.5: the top target of column c is at
    # distance sqrt((c - 10)^2 + 9); it is exactly 5 for c = 6 and c = 14 (inclusive)
    m.accumulate(np.array([[10.5, 5.0]] * 4), 0.25)
    top = m.normals[:, 1] == 1.0
    cols = m.cells[:, 1]
    inside = top & (np.abs(cols - 10) <= 4)
    assert inside.sum() == 9
    np.testing.assert_array_equal(m.deposit[inside], 0.5)
    assert not m.deposit[~inside].any()  # beyond the radius, and the bottom face (behind)
    assert m.spray_coverage == 0.0
    m.accumulate(np.array([[10.5, 5.0]] * 4), 0.25)
    assert m.spray_coverage == pytest.approx(9 / len(m.targets))
    assert not m.dose.any()


def test_spray_line_of_sight_option():
    occ = np.zeros((10, 21), dtype=np.int8)
    occ[1, :] = 1
    occ[3, 9:12] = 1  # a shield between the nozzle and the wall's middle
    g = GridMap.from_array(occ)
    lamp = np.array([[10.5, 5.5]])
    t = None
    for los in (True, False):
        m = DoseModel(g, spray=SprayConfig(enabled=True, radius_m=4.0, line_of_sight=los))
        t = target_index(m, (10.5, 2.0), (0.0, 1.0))
        m.accumulate(lamp, 1.0)
        assert (m.deposit[t] > 0) == (not los)
        assert m.dose[t] == 0.0  # UV is always occluded
    assert t is not None
    off = DoseModel(g)
    off.accumulate(lamp, 1.0)
    assert not off.deposit.any() and off.spray_coverage == 0.0


# ---------------------------------------------------------------- kernel vs reference
def test_shadow_cull_drops_exactly_the_targets_a_wall_hides_from_the_whole_cell():
    # a full-height wall at column 3 between the lamp's cell (row 2, column 1) and a block at
    # column 5: the block's west face is hidden from every point of the cell by the wall
    occ = np.zeros((5, 7), dtype=int)
    occ[:, 3] = 1
    occ[2, 5] = 1
    g = GridMap.from_array(occ)
    active = {}
    for cull in (True, False):
        geo = occlusion._Geometry(g)
        geo.shadow_cull = cull
        geo.prepare(1.5, 2.5)
        s = geo.slot[2 * g.width + 1]
        active[cull] = set(geo.act[geo.act_rng[s, 0]:geo.act_rng[s, 1]].tolist())
    model = DoseModel(g)
    hidden = target_index(model, (5.0, 2.5), (-1.0, 0.0))
    wall_face = target_index(model, (3.0, 2.5), (-1.0, 0.0))
    assert hidden in active[False] and hidden not in active[True]
    assert wall_face in active[True]
    # everything culled is behind the wall (x > 4), and the numpy reference never lights it
    ref = DoseModel(g, backend="numpy")
    corners = [(1.0, 2.0), (2.0, 2.0), (1.0, 3.0), (2.0, 3.0), (1.5, 2.5)]
    for t in active[False] - active[True]:
        assert model.targets[t][0] > 4.0
        assert not any(ref.visible(p)[t] for p in corners)


def test_fast_kernel_equals_numpy_reference_on_random_maps():
    rng = np.random.default_rng(2024)
    slots: dict[str, list[np.ndarray]] = {mode: [] for mode in OCCLUSION_MODES}
    n_pos = 0
    for i in range(50):
        h, w = (int(v) for v in rng.integers(4, 13, size=2))
        g = random_blocks(h, w, float(rng.uniform(0.1, 0.4)), rng=rng, max_block=3,
                          cell_size=float(rng.choice([0.25, 0.5, 1.0])))
        spray = SprayConfig(enabled=bool(i % 2), radius_m=float(rng.uniform(0.5, 3.0)),
                            line_of_sight=bool(i % 4 < 2))
        uv = UVConfig(power_w=float(rng.uniform(10, 200)), target_dose=float(rng.uniform(1, 50)))
        if i % 3 == 0:  # anywhere, even in obstacles or just outside the map
            pos = rng.uniform(-0.5, 0.5, (6, 2)) + rng.uniform(0, 1, (6, 2)) * [w, h]
        elif i % 3 == 1:  # near free cell centres
            pos = g.free_centers()[rng.integers(len(g.free_centers()), size=6)]
            pos = pos + rng.uniform(-0.45, 0.45, pos.shape)
        else:  # quarter-cell grid: many exactly grazing segments, lamps on cell corners
            pos = rng.integers(0, 4 * max(h, w) + 1, (6, 2)) / 4.0
        n_pos += len(pos)
        ref = DoseModel(g, uv, spray, backend="numpy")
        ref_vis = [ref.visible(p) for p in pos]
        ref_irr = [ref.irradiance(p) for p in pos]
        ref.accumulate(pos, 0.05)
        for mode in OCCLUSION_MODES:
            fast = fast_model(mode, g, uv, spray)
            for p, vis, irr in zip(pos, ref_vis, ref_irr, strict=True):
                np.testing.assert_array_equal(fast.visible(p), vis)
                np.testing.assert_allclose(fast.irradiance(p), irr, rtol=1e-13, atol=0)
            fast.accumulate(pos, 0.05)
            np.testing.assert_allclose(fast.dose, ref.dose, rtol=1e-13, atol=0)
            np.testing.assert_array_equal(fast.deposit, ref.deposit)
            assert fast.coverage == ref.coverage
            assert fast.spray_coverage == ref.spray_coverage
            assert fast.mean_dose == pytest.approx(ref.mean_dose, rel=1e-12, abs=0)
            slots[mode].append(fast._geo.slot)
    assert n_pos == 300
    for mode, arrays in slots.items():
        visited = np.concatenate(arrays)
        visited = visited[visited >= 0]
        n_sweep = np.count_nonzero(visited == kernels._SWEEP)
        expected = {"lists": n_sweep == 0, "no-cull": n_sweep == 0, "block2": n_sweep == 0,
                    "block3": n_sweep == 0,
                    "sweep": n_sweep == len(visited),
                    "budget": 0 < n_sweep < len(visited)}
        assert expected[mode], (mode, n_sweep, len(visited))


def test_reference_sees_occlusion_too():
    """Guard the reference itself: it must block what the kernel blocks on a hand case."""
    g = grid_with([(5, 10), (5, 6)], w=14)
    ref = DoseModel(g, backend="numpy")
    t = target_index(ref, (10.0, 5.5), (-1.0, 0.0))
    assert not ref.visible((2.5, 5.5))[t] and ref.visible((2.5, 9.5))[t]


# ---------------------------------------------------------------- config validation
@pytest.mark.parametrize(
    "kwargs",
    [
        {"power_w": 0.0}, {"power_w": -1.0}, {"power_w": math.nan}, {"power_w": math.inf},
        {"target_dose": 0.0}, {"target_dose": -5.0}, {"min_distance_m": 0.0},
        {"min_distance_m": math.nan}, {"enabled": 1}, {"power_w": "150"}, {"power_w": True},
    ],
)
def test_uv_config_validation(kwargs):
    with pytest.raises(ValueError):
        UVConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"radius_m": 0.0}, {"radius_m": -1.0}, {"rate": 0.0}, {"rate": math.inf},
        {"target_deposit": 0.0}, {"target_deposit": math.nan}, {"line_of_sight": "yes"},
        {"enabled": None},
    ],
)
def test_spray_config_validation(kwargs):
    with pytest.raises(ValueError):
        SprayConfig(**kwargs)


def test_configs_are_frozen_and_defaults():
    uv = UVConfig()
    assert (uv.enabled, uv.power_w, uv.target_dose, uv.min_distance_m) == (True, 150.0, 100.0, 0.05)
    assert SprayConfig().enabled is False
    with pytest.raises(AttributeError):
        uv.power_w = 1.0  # type: ignore[misc]


def test_model_argument_validation():
    g = grid_with([(1, 1)])
    with pytest.raises(ValueError):
        DoseModel(g.occupancy)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        DoseModel(g, SprayConfig())  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        DoseModel(g, backend="cuda")


# ------------------------------------------------------------------ cut-off and named inputs
def _trajectory(grid: GridMap, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    free = grid.free_centers()
    return free[rng.integers(len(free), size=n)] + rng.uniform(-0.45, 0.45, (n, 2))


@pytest.mark.parametrize("range_m", [2.5, 6.0])
def test_cutoff_dose_within_its_stated_bound(range_m):
    from disinfect_env.maps import random_blocks

    for grid in (builtin_maps()["rooms30"], random_blocks(48, 48, rng=np.random.default_rng(5))):
        pos = _trajectory(grid, 300, 1)
        dt = 0.05
        cut = DoseModel(grid, UVConfig(range_m=range_m))
        full = DoseModel(grid, UVConfig())
        cut.accumulate(pos, dt)
        full.accumulate(pos, dt)
        lost = full.dose - cut.dose
        bound = UVConfig(range_m=range_m).dose_error_bound(dt * len(pos))
        assert lost.min() >= 0.0 and lost.max() <= bound
        assert lost.max() > 0.0  # the cut-off does remove something on these maps
        # within the range nothing changes: the targets near every lamp position agree
        d = np.hypot(*(cut.targets[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        near_only = (d <= range_m).all(axis=1)
        assert np.array_equal(cut.dose[near_only], full.dose[near_only])


@pytest.mark.parametrize("range_m", [1.5, 4.0, 9.0])
def test_cutoff_lists_visit_the_rows_in_reach_and_equal_a_visit_of_every_target(range_m):
    """With a cut-off a block's lists visit only the cell rows and columns within reach:
    the same lists, entry for entry, as a visit of every target (an empty row_ptr)."""
    from disinfect_env.disinfection.kernels import _build_cell
    from disinfect_env.maps import floor_plan, random_blocks

    for grid in (floor_plan(16.0, 12.0, cell_size=0.1, rng=np.random.default_rng(3)),
                 random_blocks(48, 48, rng=np.random.default_rng(5)), builtin_maps()["rooms30"]):
        g = DoseModel(grid, UVConfig(range_m=range_m))._geo
        rng = np.random.default_rng(1)
        k = g.block
        skipped = active = 0
        for cx, cy in grid.free_centers()[rng.choice(len(grid.free_centers()), 40)]:
            c, r = int(cx) // k, int(cy) // k
            box = (float(c * k), float(r * k), float(min((c + 1) * k, g.width)),
                   float(min((r + 1) * k, g.height)))
            outs = []
            for rows in (g.row_ptr, np.zeros(0, dtype=np.int64)):
                ptr, act = np.empty_like(g._ptr), np.empty_like(g._act)
                idx = np.empty(1 << 18, dtype=np.int32)
                n, na = _build_cell(*box, g.geo, g.reach, g.index, ptr, idx, act,
                                    np.zeros_like(g._stamp), True, rows, g.tcol)
                outs.append((n, na, ptr[:na + 1].copy(), idx[:n].copy(), act[:na].copy()))
            (n1, a1, *l1), (n2, a2, *l2) = outs
            assert (n1, a1) == (n2, a2) and all(np.array_equal(x, y) for x, y in zip(l1, l2))
            active += a1
            gap = np.hypot(np.maximum(np.maximum(box[0] - g.tgt[:, 0], g.tgt[:, 0] - box[2]), 0),
                           np.maximum(np.maximum(box[1] - g.tgt[:, 1], g.tgt[:, 1] - box[3]), 0))
            skipped += int((gap > g.reach + 2.0).sum())
        assert skipped > 0 and active > 0  # rows and columns left out, lists not empty


def test_a_reach_beyond_any_map_takes_every_target():
    """Review finding: a cut-off of 1e19 m or more overflowed the row window's integers and
    left every list empty (zero dose). Such a reach visits every target: the exact doses."""
    grid = builtin_maps()["paper20"]
    pos = _trajectory(grid, 30, 4)
    exact = DoseModel(grid, UVConfig())
    exact.accumulate(pos, 0.1)
    assert exact.dose.sum() > 0.0
    for range_m in (1e6, 1e19, 1e30):
        far = DoseModel(grid, UVConfig(range_m=range_m))
        far.accumulate(pos, 0.1)
        assert np.array_equal(far.dose, exact.dose)


def test_a_geometry_pickled_before_the_row_windows_still_builds_its_lists():
    import pickle

    from disinfect_env.disinfection.occlusion import _Geometry

    grid = builtin_maps()["rooms30"]
    pos = _trajectory(grid, 30, 5)
    new = DoseModel(grid, UVConfig(range_m=4.0))
    geo = new._geo
    state = {k: v for k, v in geo.__dict__.items() if k not in ("row_ptr", "tcol")}
    old = object.__new__(type(geo))
    old.__setstate__(pickle.loads(pickle.dumps(state)))
    assert np.array_equal(old.row_ptr, geo.row_ptr) and np.array_equal(old.tcol, geo.tcol)
    ref = DoseModel(grid, UVConfig(range_m=4.0))
    ref._geo = _Geometry(grid, ref._geo.reach)  # a geometry of its own, lists built afresh
    new._geo = old
    new.accumulate(pos, 0.1)
    ref.accumulate(pos, 0.1)
    assert new.dose.sum() > 0.0 and np.array_equal(new.dose, ref.dose)


def test_cutoff_kernel_equals_numpy_reference():
    grid = builtin_maps()["rooms30"]
    pos = _trajectory(grid, 40, 2)
    uv = UVConfig(range_m=4.0)
    fast = DoseModel(grid, uv)
    ref = DoseModel(grid, uv, backend="numpy")
    fast.accumulate(pos, 0.1)
    ref.accumulate(pos, 0.1)
    assert np.allclose(fast.dose, ref.dose, rtol=1e-12, atol=1e-12)
    for p in pos[:10]:
        assert np.array_equal(fast.visible(p), ref.visible(p))


def test_bad_range_and_named_kernel_inputs():
    with pytest.raises(ValueError, match="range_m"):
        UVConfig(range_m=0.0)
    with pytest.raises(ValueError, match="range_m"):
        UVConfig(range_m="far")
    m = DoseModel(builtin_maps()["paper20"], UVConfig(range_m=7.0))
    assert m._params.range_m == 7.0 and m._params.uv_on is True
    assert int(kernels.KernelStatus.DONE) == -1 and int(kernels.KernelStatus.NOT_FINITE) == -2


@pytest.mark.parametrize("block", [1, 3])
def test_one_call_with_k_positions_gives_the_doses_of_k_calls(block):
    grid = random_blocks(30, 30, 0.25, rng=np.random.default_rng(8), max_block=3)
    pos = grid.free_centers()[np.random.default_rng(9).integers(0, 400, 60)]
    pos = np.repeat(pos, 3, axis=0) + np.random.default_rng(10).uniform(-0.4, 0.4, (180, 2))
    whole, parts = DoseModel(grid), DoseModel(grid)
    whole._geo = occlusion._Geometry(grid, block=block)
    parts._geo = occlusion._Geometry(grid, block=block)
    whole.accumulate(pos, 0.05)
    for p in pos:
        parts.accumulate(p[None, :], 0.05)
    np.testing.assert_array_equal(whole.dose, parts.dose)
    assert whole.coverage == parts.coverage
    assert whole.mean_dose == pytest.approx(parts.mean_dose, rel=1e-12)
    assert whole.dose_sufficiency == pytest.approx(parts.dose_sufficiency, rel=1e-12)
    assert whole.mean_dose == pytest.approx(float(np.mean(whole.dose)), rel=1e-12)


def test_long_runs_in_one_block_are_taken_in_chunks_with_the_same_doses():
    """More consecutive positions in one block than the kernel holds at once (RUN_CHUNK):
    the doses are those of one position per call, bit for bit, with and without spray."""
    grid = random_blocks(30, 30, 0.25, rng=np.random.default_rng(8), max_block=3)
    centres = grid.free_centers()[np.random.default_rng(11).integers(0, 400, 12)]
    n_run = 4 * kernels.RUN_CHUNK + 3
    pos = np.repeat(centres, n_run, axis=0) + np.random.default_rng(12).uniform(
        -0.05, 0.05, (12 * n_run, 2))
    for spray in (SprayConfig(), SprayConfig(enabled=True, radius_m=2.0, line_of_sight=True)):
        whole, parts = DoseModel(grid, spray=spray), DoseModel(grid, spray=spray)
        whole.accumulate(pos, 0.05)
        for p in pos:
            parts.accumulate(p[None, :], 0.05)
        np.testing.assert_array_equal(whole.dose, parts.dose)
        np.testing.assert_array_equal(whole.deposit, parts.deposit)
        assert whole.coverage == parts.coverage and whole.dose.any()
        assert whole.mean_dose == pytest.approx(parts.mean_dose, rel=1e-12)


def test_the_box_index_bucket_size_does_not_change_the_lists():
    """The buckets _build_cell walks only choose which boxes it tests: with 4-cell buckets
    and with the default (metres-based) ones every block gets the same active targets, each
    with the same candidate boxes."""
    from disinfect_env.geometry import BoxIndex
    from disinfect_env.maps.generators import floor_plan

    grid = floor_plan(12.0, 12.0, cell_size=0.05, rng=np.random.default_rng(5))
    assert occlusion._Geometry.index_cells(grid.cell_size) == 16.0
    pts = grid.free_centers()[np.random.default_rng(6).integers(0, len(grid.free_centers()), 12)]
    lists = []
    for size in (4.0, None):
        g = occlusion._Geometry(grid, 4.0 / grid.cell_size)
        if size is not None:
            g.index = BoxIndex(g.boxes, margin=0.0, size=size).arrays
        out = []
        for x, y in pts:
            g.prepare(x, y)
            s = g.slot[(min(int(y), g.height - 1) // g.block) * g.bw
                       + min(int(x), g.width - 1) // g.block]
            a0, a1 = g.act_rng[s]
            out.append([(int(g.act[a]), sorted(g.pool[g.aptr[a]:g.aptr[a + 1]].tolist()))
                        for a in range(a0, a1)])
        lists.append(out)
    assert lists[0] == lists[1]
    assert sum(len(x) for x in lists[0]) > 100 and any(c for x in lists[0] for _, c in x)


def test_dose_sufficiency_stays_in_0_1_and_old_pickles_load():
    """The running sufficiency sum of a fully covered map may round above 1: the property
    is clamped; a model pickled with three statistics (before the sum was kept) gets it."""
    import pickle

    grid = random_blocks(12, 12, 0.2, rng=np.random.default_rng(4), max_block=2)
    m = DoseModel(grid, UVConfig(target_dose=1e-6))
    m.accumulate(grid.free_centers(), 1.0)
    assert m.coverage == 1.0 and m.dose_sufficiency == 1.0
    old = pickle.loads(pickle.dumps(m))
    old._stats = old._stats[:3].copy()
    again = pickle.loads(pickle.dumps(old))
    assert len(again._stats) == 4 and again.dose_sufficiency == 1.0
    again.accumulate(grid.free_centers()[:3], 0.1)
    assert again.coverage == 1.0
