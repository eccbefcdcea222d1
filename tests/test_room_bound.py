"""The certified room bound's parts (agents.room.travel) against closed forms and brute
force, and against executed plans in physics on generated maps."""

import itertools
import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from agents import make_room_planner
from agents.room.travel import (
    Geodesic,
    dwell_dual,
    held_karp_path,
    must_visit_bound,
    radial_bound,
    weighted_travel_bound,
)

# an open floor: only the four outer walls of a 20 x 20 room
WALLS = np.array([[-1.0, -1.0, 0.0, 21.0], [20.0, -1.0, 21.0, 21.0],
                  [-1.0, -1.0, 21.0, 0.0], [-1.0, 20.0, 21.0, 21.0]])


def test_geodesic_is_euclidean_on_an_open_floor_and_goes_round_a_wall():
    geo = Geodesic(WALLS, 0.3)
    sq = np.array([[5.0, 5.0, 6.0, 6.0], [12.0, 2.0, 13.0, 3.0], [1.0, 1.0, 1.5, 1.5]])
    d = geo.point_to_squares((2.0, 2.0), sq)
    assert d == pytest.approx([math.hypot(3.0, 3.0), 10.0, math.hypot(0.5, 0.5)])
    # a wall x in [9, 10], y in [0, 15]: from (5, 5) to (14, 5) the robot (radius 0.3) goes
    # round its end at y = 15 + 0.3 / sqrt 2 (the dilated corner), never less
    walls = np.vstack([WALLS, [[9.0, 0.0, 10.0, 15.0]]])
    geo = Geodesic(walls, 0.3)
    e = 0.3 / math.sqrt(2.0)
    cy = 15.0 + e
    around = (math.hypot(9.0 - e - 5.0, cy - 5.0) + (1.0 + 2 * e)
              + math.hypot(14.0 - (10.0 + e), cy - 5.0))
    d = geo.point_to_squares((5.0, 5.0), np.array([[14.0, 5.0, 14.0, 5.0]]))[0]
    assert around * (1 - 1e-5) <= d <= around
    # between two sets on either side: the same path less what the sets give
    A = np.array([[4.0, 4.0, 5.0, 5.0]])
    B = np.array([[14.0, 4.0, 15.0, 5.0]])
    dab = geo.set_distance(A, B)
    assert dab <= geo.point_to_squares((5.0, 5.0), B)[0] + 1e-9
    assert dab > 9.0  # far more than the 9 units straight through the wall
    assert geo.set_distance(A, A) == 0.0


def test_held_karp_is_the_brute_force_shortest_open_path():
    rng = np.random.default_rng(3)
    for n in (1, 2, 4, 6):
        D = rng.uniform(0.0, 10.0, (n + 1, n + 1))
        best = min(D[0, p[0]] + sum(D[a, b] for a, b in zip(p[:-1], p[1:]))
                   for p in itertools.permutations(range(1, n + 1)))
        assert held_karp_path(D) == pytest.approx(best)


# the one-face case of B0 and B1: a dim cell at the start (irradiance bound U_A) and a
# bright one (U_B) whose cell lies D_far from the start point, on a long open floor
U_A, U_B, H1, V1, START1 = 0.5, 2.0, 100.0, 0.5, (2.5, 2.5)
LONG_WALLS = np.array([[-1.0, -1.0, 0.0, 21.0], [80.0, -1.0, 81.0, 21.0],
                       [-1.0, -1.0, 81.0, 0.0], [-1.0, 20.0, 81.0, 21.0]])


def _one_face(D_far: float, walls: np.ndarray = LONG_WALLS):
    """(U, squares, geo) of the one-face case (whole cells: the bounds take each set as the
    cells holding it)."""
    sq = np.array([[2.0, 2.0, 3.0, 3.0], [2.5 + D_far, 2.0, 3.5 + D_far, 3.0]])
    return csr_matrix(np.array([[U_A, U_B]])), sq, Geodesic(walls, 0.3)


def test_radial_bound_closed_form_one_face_two_squares():
    """One face, a square A at the start (irradiance bound u_a) and a brighter square B
    rho away (u_b). Dwell alone: H / u_b. Radial: B cannot be reached before
    c = rho / v - dt, so at least c seconds go to A: T = c + (H - u_a c) / u_b."""
    u_a, u_b, H, rho, v, dt = 0.5, 2.0, 100.0, 10.0, 0.5, 0.025
    U = csr_matrix(np.array([[u_a, u_b]]))
    c = rho / v - dt
    got = radial_bound(U, np.array([H]), np.array([0.0, rho]), v, dt)
    assert got == pytest.approx(c + (H - u_a * c) / u_b, rel=3e-6)
    assert got <= c + (H - u_a * c) / u_b
    # B next to the start: the radial constraint is slack, the dwell bound H / u_b
    assert radial_bound(U, np.array([H]), np.array([0.0, 0.01]), v, dt) == pytest.approx(
        H / u_b, rel=3e-6)


@pytest.mark.parametrize("D_far", [9.5, 59.5])
def test_must_visit_bound_closed_form_one_face(D_far):
    """One face on an open floor: a dim cell at the start (u_a) and a bright cell D_far
    away (u_b). Before H / u_b no trajectory can cover; up to H / u_a only the bright cell
    serves, D_far away: T is infeasible while v T < D_far. So B0 = max(H / u_b,
    min(H / u_a, D_far / v))."""
    u_a, u_b, H, v, start = U_A, U_B, H1, V1, START1
    U, sq, geo = _one_face(D_far)
    want = max(H / u_b, min(H / u_a, D_far / v))
    got, info = must_visit_bound(U, np.array([H]), sq, start, geo, v, lo=10.0, iters=40)
    assert got <= want and got == pytest.approx(want, rel=1e-6)


@pytest.mark.parametrize("D_far", [9.5, 59.5])
def test_weighted_travel_bound_closed_form_one_face(D_far):
    """B1 on B0's case: a dim cell at the start (u_a) and a bright one D_far away (u_b).
    The dual weight is mu = 1 / u_b (LB0 = H / u_b), so phi = u_a / u_b = 0.25 at the start
    cell and 1 at the bright one. While T < H / u_a the bright cell must be visited: with
    10 bands, the 7 whose level set {phi >= 1 - lam} holds the bright cell alone charge the hop
    from the start point (D_far - e), the 2 whose set holds both cells the hop between them
    (D_far - 0.5 - e; the start is in its cell), e = v dt. So B1 = H / u_b + W / v with
    W = 0.1 (7 (D_far - e) + 2 (D_far - 0.5 - e)): above the dwell and must-visit bounds
    and below the time of one plan of this model (drive there, then dwell)."""
    u_a, u_b, H, v, start, dt = U_A, U_B, H1, V1, START1, 0.025
    U, sq, geo = _one_face(D_far)
    mu, phi, lb0 = dwell_dual(U, np.array([H]))
    assert lb0 == pytest.approx(H / u_b, rel=1e-8) and lb0 <= H / u_b
    assert phi == pytest.approx([u_a / u_b, 1.0], rel=1e-8) and phi.max() < 1.0
    e = v * dt
    W = 0.1 * (7 * (D_far - e) + 2 * (D_far - 0.5 - e))
    want = H / u_b + W / v
    assert want < H / u_a  # the bright cell is a must-visit set all the way up
    for counts in (1, (1, 3)):  # one face: every count picks it
        got, info = weighted_travel_bound(U, np.array([H]), sq, start, geo, v, dt, lo=10.0,
                                          n_faces=counts, levels=10, iters=40)
        assert got <= want and got == pytest.approx(want, rel=1e-6)
        assert info["lb0"] == lb0 and info["travel_s"] == pytest.approx(W / v, rel=1e-6)
    b0, _ = must_visit_bound(U, np.array([H]), sq, start, geo, v, lo=10.0, iters=40)
    assert got > max(H / u_b, b0)
    assert got <= D_far / v + H / u_b  # drive to the bright cell, then dwell there


def test_dwell_dual_is_feasible_and_matches_the_dwell_lp():
    """The dual weights of a random dwell LP: phi <= 1 everywhere and sum mu H equals the
    primal optimum (strong duality) to solver accuracy, never above it."""
    from agents.execution.dose_speed import min_time_lp

    rng = np.random.default_rng(5)
    U = csr_matrix(rng.uniform(0.0, 1.0, (6, 30)) * (rng.uniform(size=(6, 30)) < 0.5))
    H = rng.uniform(5.0, 10.0, 6)
    t, _ = min_time_lp(U, np.zeros(30), H)
    mu, phi, lb0 = dwell_dual(U, H)
    assert (mu >= 0).all() and phi.max() < 1.0
    assert phi == pytest.approx(U.T @ mu)
    assert lb0 <= t.sum() * (1 + 1e-9) and lb0 == pytest.approx(t.sum(), rel=1e-6)


def test_weighted_travel_helpers_against_their_plain_forms():
    """The batched pieces of B1 against the plain ones: ``set_distances`` is
    ``set_distance`` set by set, ``_through_sets`` the shortest-path closure of the whole
    graph restricted to its nodes, and ``_free_sets`` puts every input square (side 1/3, a
    split whose corners are not exact in floats) in exactly one set."""
    from agents.room.travel import _closure, _free_sets, _Sets, _through_sets

    rng = np.random.default_rng(9)
    walls = np.vstack([WALLS, [[9.0, 0.0, 10.0, 15.0], [4.0, 8.0, 7.0, 9.0]]])
    geo = Geodesic(walls, 0.3)
    h = 1.0 / 3.0
    lat = np.array([(i, j) for i in range(60) for j in range(60)], dtype=float) * h
    sq = np.column_stack([lat, lat + h])
    inside = rng.uniform(size=len(sq)) < 0.15
    sets = _free_sets(sq, inside, 10)
    got = np.vstack(sets)
    assert len(got) == int(inside.sum())
    assert {tuple(r) for r in got} == {tuple(r) for r in sq[inside]}
    packed = _Sets(sets, geo)
    A = np.array([[1.0, 1.0, 2.0, 2.0], [12.0, 3.0, 13.0, 4.0]])
    gA = geo.entry(A)
    many = geo.set_distances(A, gA, geo.reach(gA), packed)
    one = [geo.set_distance(A, c) for c in sets]
    assert many == pytest.approx(one, abs=1e-12)
    n, m = 4, 7
    full = rng.uniform(0.0, 5.0, (n + m, n + m))
    full[rng.uniform(size=full.shape) < 0.3] = np.inf
    full = np.minimum(full, full.T)  # symmetric, as B1's distances are
    full[0, n] = full[n, 0] = 0.0  # a zero-length edge is an edge
    np.fill_diagonal(full, 0.0)
    C = _closure(np.ascontiguousarray(full[n:, n:]))
    got = _through_sets(np.ascontiguousarray(full[:n, :n]),
                        np.ascontiguousarray(full[:n, n:]), C)
    assert got == pytest.approx(_closure(full)[:n, :n])


def test_bound_parts_without_faces_and_a_bad_step():
    U, sq, geo = _one_face(9.5, WALLS)
    assert must_visit_bound(U, np.zeros(1), sq, START1, geo, V1, lo=1.0)[0] == 0.0
    assert weighted_travel_bound(U, np.zeros(1), sq, START1, geo, V1, 0.025,
                                 lo=1.0)[0] == 0.0
    with pytest.raises(ValueError, match="dose_step_s"):
        weighted_travel_bound(U, np.ones(1), sq, START1, geo, V1, 0.0, lo=1.0)
    with pytest.raises(ValueError, match="dose_step_s"):
        make_room_planner("lower-bound", dose_step_s=0.0)


def test_weighted_travel_bound_when_the_bright_cell_is_walled_off():
    """B0's case with a wall between the start and the bright cell: while T < H / u_a the
    bright cell is the face's only must-visit set and no curve reaches it, so every such T
    is certified; from H / u_a on the dim start cell serves. B1 = H / u_a (to bisection)."""
    U, sq, geo = _one_face(9.5, np.vstack([WALLS, [[9.0, -1.0, 10.0, 21.0]]]))
    got, info = weighted_travel_bound(U, np.array([H1]), sq, START1, geo, V1, 0.025,
                                      lo=10.0, iters=40)
    assert got <= H1 / U_A and got == pytest.approx(H1 / U_A, rel=1e-6)
    assert info["travel_s"] == math.inf


def test_bound_parts_on_a_generated_map():
    """Every part on a generated 24 x 24 rooms map (never a tuning map): the bound is the
    largest part, dwell-bound is the dwell part, and the radial part is at least the dwell
    part (it is the dwell LP with constraints added)."""
    from disinfect_env.maps import rooms

    grid = rooms(24, 24, rng=np.random.default_rng(12))
    lb = make_room_planner("lower-bound").plan(grid)
    parts = lb.info["bound_parts"]
    assert lb.total_time_s == max(parts.values()) == lb.lower_bound_s
    assert parts["radial"] >= parts["dwell"] * (1 - 1e-6)
    assert set(parts) == {"dwell", "radial", "must_visit", "weighted_travel"}
    assert make_room_planner("dwell-bound").plan(grid).total_time_s == parts["dwell"]
    assert all(v > 0 for v in parts.values())


@pytest.mark.parametrize("kind,seed", [("rooms", 21), ("blocks", 22)])
def test_no_executed_plan_beats_the_bound(kind, seed):
    """conroy executed in physics on generated maps (small, to keep the test fast; the
    bench runs larger ones) takes no less than the certified bound."""
    from types import SimpleNamespace

    from disinfect_env.maps import random_blocks, rooms
    from experiments.room import run_room_job

    gen = {"rooms": rooms, "blocks": random_blocks}[kind]
    grid = gen(14, 14, rng=np.random.default_rng(seed))
    row = run_room_job(SimpleNamespace(method="conroy", map_spec=grid, seed=0, params={},
                                       env={}))
    assert row["success"] and row["collisions"] == 0
    assert row["time_to_full_coverage_s"] >= row["lower_bound_s"] > 0
    assert row["time_over_bound"] >= 1.0


def test_room_leaderboard_prints_the_bracket():
    from experiments.leaderboard import aggregate, leaderboard_markdown
    from experiments.schema import ROOM_AGG_METRICS

    def row(method, t, executed=True, success=True):
        return {"mission": "room", "method": method, "map": "m", "seed": 0, "success": success,
                "time_to_full_coverage_s": t, "total_time_s": t, "lower_bound_s": 100.0,
                "time_over_bound": t / 100.0, "executed": executed}

    rows = [row("lower-bound", 100.0, executed=False), row("conroy", 700.0),
            row("csa-room", 420.0), row("sweep", float("nan"), success=False)]
    board = aggregate(rows, ROOM_AGG_METRICS, rank_by="total_time_s")
    md = leaderboard_markdown(board, rows, room=True)
    assert "Bracket of the optimum: [100 s (lower-bound), 420 s (csa-room, 4.20x the bound)]" in md
    assert "time over bound" in md
