"""Tabular Q-learning planner (agents.planners.qlearning) against hand-computed grid optima."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from agents import NoPathError, make_planner
from agents.planners.qlearning import MOVE_LENGTH, MOVES, grid_mdp, train_q
from disinfect_env.geometry import path_is_valid, segments_free
from disinfect_env.maps import GridMap, builtin_maps, parse_text_map, random_blocks

# S at row 0, T at row 2; the only way round is along row 0, down column 4, back along row 2
# (the diagonals (0,3)->(1,4) and (1,4)->(2,3) would cut the corner of cell (1, 3)).
CORRIDOR = parse_text_map("S....\n####.\nT....\n")
CORRIDOR_PATH = [(0.5 + c, 0.5) for c in range(5)] + [(4.5, 1.5)] + [
    (4.5 - c, 2.5) for c in range(5)
]


def grid_shortest(grid: GridMap, clearance: float = 0.0) -> float:
    """8-connected shortest path length between the start and goal cells, by Dijkstra on
    moves checked with the geometry module itself (independent of grid_mdp's rule)."""
    cells = grid.free_cells()
    index = {(int(r), int(c)): i for i, (r, c) in enumerate(cells)}
    rows, cols, w = [], [], []
    for i, (r, c) in enumerate(cells):
        for dr, dc in MOVES:
            j = index.get((int(r + dr), int(c + dc)))
            if j is None:
                continue
            a = np.array([[c + 0.5, r + 0.5]])
            b = np.array([[c + dc + 0.5, r + dr + 0.5]])
            if segments_free(a, b, grid.boxes, clearance)[0]:
                rows.append(i)
                cols.append(j)
                w.append(math.hypot(dr, dc))
    m = coo_matrix((w, (rows, cols)), shape=(len(cells),) * 2).tocsr()
    d = dijkstra(m, indices=index[grid.cell_of(grid.start)])
    return float(d[index[grid.cell_of(grid.goal)]])


def test_corridor_returns_the_optimal_grid_path():
    for seed in range(5):
        r = make_planner("q-learning", seed=seed).plan(CORRIDOR)
        assert np.array_equal(r.waypoints, CORRIDOR_PATH)
        assert r.length == pytest.approx(10.0)
        assert r.turns == 2


def test_open_room_length_is_octile_distance():
    g = GridMap.from_array(np.zeros((4, 6), dtype=int), start=(0.5, 0.5), goal=(5.5, 3.5))
    for seed in range(3):
        r = make_planner("q-learning", seed=seed).plan(g)
        assert r.length == pytest.approx(3 * math.sqrt(2) + 2)


def test_builtin_maps_reach_the_grid_optimum():
    for g in (builtin_maps()[k] for k in ("paper20", "rooms30")):
        want = grid_shortest(g)
        for seed in range(3):
            r = make_planner("q-learning", seed=seed).plan(g)
            assert r.length == pytest.approx(want, abs=1e-9)
            assert r.info["rounds"] == 1


def test_random_maps_never_beat_the_grid_optimum():
    hits = 0
    n = 0
    for i in range(25):
        rng = np.random.default_rng(i)
        g = random_blocks(10, 10, 0.3, rng=rng)
        want = grid_shortest(g)
        r = make_planner("q-learning", seed=i, episodes=400).plan(g)
        n += 1
        assert r.length >= want - 1e-9
        hits += r.length == pytest.approx(want, abs=1e-9)
    assert hits >= 0.8 * n


@pytest.mark.parametrize("clearance", [0.0, 0.3, 0.6])
def test_mdp_moves_follow_the_geometry_rule(clearance):
    for i in range(5):
        g = random_blocks(9, 11, 0.35, rng=np.random.default_rng(50 + i))
        cells, nxt = grid_mdp(g, clearance)
        k, a = np.nonzero(np.ones_like(nxt, dtype=bool))
        p0 = np.column_stack([cells[k, 1] + 0.5, cells[k, 0] + 0.5])
        p1 = p0 + MOVES[a][:, ::-1]
        r2, c2 = cells[k, 0] + MOVES[a, 0], cells[k, 1] + MOVES[a, 1]
        inside = (r2 >= 0) & (r2 < g.height) & (c2 >= 0) & (c2 < g.width)
        free = np.zeros(len(k), dtype=bool)
        free[inside] = g.occupancy[r2[inside], c2[inside]] == 0
        ok = free & segments_free(p0, p1, g.boxes, clearance)
        if clearance >= 0.5:  # the target centre must be usable too
            usable = {(int(r), int(c)) for r, c in cells}
            ok &= np.array([(int(r), int(c)) in usable for r, c in zip(r2, c2)])
        assert np.array_equal(nxt[k, a] >= 0, ok)


def test_learning_curve_and_info():
    g = builtin_maps()["paper20"]
    r = make_planner("q-learning", seed=0, episodes=500).plan(g)
    ret = np.array(r.info["returns"])
    assert len(ret) == r.info["episodes"] == 500 * r.info["rounds"]
    assert sum(r.info["episode_steps"]) == r.info["steps"]
    assert ret[-50:].mean() > ret[:50].mean()
    # an undiscounted greedy episode would collect goal_reward - length; late returns get close
    assert ret.max() == pytest.approx(10.0 - grid_shortest(g), abs=1e-9)


def test_training_converges_to_minus_distance():
    # alpha = gamma = 1 on a deterministic chain: Q(s, best a) = goal_reward - distance
    occ = np.zeros((1, 6), dtype=int)
    g = GridMap.from_array(occ, start=(0.5, 0.5), goal=(5.5, 0.5))
    cells, nxt = grid_mdp(g)
    Q, *_ = train_q(nxt, 0, 5, 300, max_steps=50, goal_reward=0.0, seed=1)
    assert np.allclose(Q[:5].max(axis=1), -(5 - np.arange(5)), atol=1e-12)
    # N and S are blocked moves: penalty 2, stay, then the best value from the same cell
    for a in (1, 3):
        assert np.allclose(Q[:5, a], -2.0 - (5 - np.arange(5)), atol=1e-12)


def test_failure_paths():
    occ = np.zeros((6, 6), dtype=int)
    occ[:, 2] = 1
    g = GridMap.from_array(occ, start=(0.5, 0.5), goal=(5.5, 5.5))
    with pytest.raises(NoPathError, match="not reachable"):
        make_planner("q-learning", seed=0).plan(g)
    g = builtin_maps()["rooms30"]
    with pytest.raises(NoPathError, match="greedy"):
        make_planner("q-learning", seed=0, episodes=1, max_steps=3, max_rounds=1).plan(g)


def test_clearance_and_off_centre_endpoints():
    g = GridMap.from_array(np.zeros((8, 8), dtype=int))
    start, goal = (1.2, 1.7), (6.6, 6.1)
    r = make_planner("q-learning", seed=0, clearance=0.6).plan(g, start, goal)
    assert path_is_valid(r.waypoints, g.boxes, start, goal, 0.6)
    assert np.all(np.mod(r.waypoints[1:-1], 1.0) == 0.5)


def test_same_seed_same_result():
    g = builtin_maps()["rooms30"]
    a = make_planner("q-learning", seed=3, episodes=200).plan(g)
    b = make_planner("q-learning", seed=3, episodes=200).plan(g)
    c = make_planner("q-learning", seed=4, episodes=200).plan(g)
    assert np.array_equal(a.waypoints, b.waypoints)
    assert a.info["returns"] == b.info["returns"]
    assert a.info["returns"] != c.info["returns"]


def test_move_table():
    assert MOVES.shape == (8, 2) and len({tuple(m) for m in MOVES}) == 8
    assert np.allclose(MOVE_LENGTH, np.hypot(*MOVES.T))


@pytest.mark.parametrize(
    "kw",
    [{"episodes": 0}, {"alpha": 0.0}, {"gamma": 1.5}, {"epsilon": 2.0},
     {"epsilon_decay": 0.0}, {"collision_penalty": -1.0}, {"max_rounds": 0}],
)
def test_bad_parameters(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        make_planner("q-learning", **kw)
