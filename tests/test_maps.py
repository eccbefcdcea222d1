"""GridMap, file formats, built-ins, generators, inflation and reachability."""

import pickle

import numpy as np
import pytest

from disinfect_env.maps import (
    GridMap,
    MapFormatError,
    builtin_maps,
    get_map,
    load_map,
    load_scen,
    maze,
    merge_rectangles,
    parse_movingai_map,
    parse_text_map,
    random_blocks,
    random_query,
    rooms,
)


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------ text format
def test_text_map_coordinates_row0_is_y0(tmp_path):
    p = write(tmp_path, "m.txt", "S.#\n...\n#.T\n")
    g = load_map(p)
    assert g.shape == (3, 3)
    assert g.occupancy[0, 2] == 1 and g.occupancy[2, 0] == 1
    assert g.start == (0.5, 0.5)  # row 0, col 0
    assert g.goal == (2.5, 2.5)
    assert g.name == "m"


@pytest.mark.parametrize(
    "text",
    ["0 0 1\n0 S 0\nT 0 0\n", "0,0,1\n0,S,0\nT,0,0\n", "0, 0, 1\n0, S, 0\nT, 0, 0\n",
     "..#\n.S.\n\n\nT..\n", "..@\n.S.\nT..\n"],
)
def test_text_map_separators_and_blank_lines(text):
    g = parse_text_map(text)
    assert g.occupancy.tolist() == [[0, 0, 1], [0, 0, 0], [0, 0, 0]]
    assert g.start == (1.5, 1.5) and g.goal == (0.5, 2.5)


def test_ragged_rows_error_names_file_and_line(tmp_path):
    p = write(tmp_path, "ragged.txt", "...\n..\n...\n")
    with pytest.raises(MapFormatError, match=r"ragged\.txt, line 2") as e:
        load_map(p)
    assert isinstance(e.value, ValueError)
    assert e.value.line == 2


def test_unknown_character_error_names_column(tmp_path):
    p = write(tmp_path, "bad.txt", "...\n.x.\n")
    with pytest.raises(MapFormatError, match=r"bad\.txt, line 2, column 2: unknown cell"):
        load_map(p)


def test_unknown_character_column_with_separators():
    with pytest.raises(MapFormatError, match=r"line 1, column 5"):
        parse_text_map("0 0 z 0\n0 0 0 0\n")


def test_two_starts_is_an_error(tmp_path):
    p = write(tmp_path, "two.txt", "S..\n..S\n")
    with pytest.raises(MapFormatError, match=r"line 2, column 3: more than one S"):
        load_map(p)


def test_two_targets_is_an_error():
    with pytest.raises(MapFormatError, match=r"more than one T"):
        parse_text_map("T.T\n...\n")


def test_empty_file_is_an_error(tmp_path):
    p = write(tmp_path, "empty.txt", "\n\n  \n")
    with pytest.raises(MapFormatError, match=r"empty\.txt: the map is empty"):
        load_map(p)


def test_double_separator_is_an_error():
    with pytest.raises(MapFormatError, match=r"line 1"):
        parse_text_map("0,,0\n")


def test_missing_file():
    with pytest.raises(FileNotFoundError):
        load_map("does/not/exist.txt")


# ------------------------------------------------------------------ MovingAI
MOVINGAI = "type octile\nheight 3\nwidth 4\nmap\n..@.\n.TG.\nOW.S\n"


def test_movingai_map(tmp_path):
    g = load_map(write(tmp_path, "x.map", MOVINGAI))
    assert g.occupancy.tolist() == [[0, 0, 1, 0], [0, 1, 0, 0], [1, 1, 0, 0]]


def test_movingai_bad_terrain():
    with pytest.raises(MapFormatError, match=r"line 6, column 2: unknown terrain"):
        parse_movingai_map("type octile\nheight 2\nwidth 2\nmap\n..\n.x\n")


def test_movingai_wrong_height():
    with pytest.raises(MapFormatError, match="header says 3"):
        parse_movingai_map("type octile\nheight 3\nwidth 2\nmap\n..\n..\n")


def test_movingai_no_map_line():
    with pytest.raises(MapFormatError, match="no 'map' line"):
        parse_movingai_map("type octile\nheight 3\nwidth 2\n")


def test_scen(tmp_path):
    p = write(tmp_path, "x.scen", "version 1\n0\tx.map\t4\t3\t0\t0\t3\t2\t3.8284\n")
    (sc,) = load_scen(p)
    assert sc.start == (0.5, 0.5) and sc.goal == (3.5, 2.5)
    assert sc.optimal_length == pytest.approx(3.8284)
    assert (sc.bucket, sc.map_name, sc.width, sc.height) == (0, "x.map", 4, 3)


# ------------------------------------------------------------------ bad queries
def test_start_in_obstacle():
    g = GridMap.from_array([[0, 1], [0, 0]])
    with pytest.raises(ValueError, match=r"start \(1\.5, 0\.5\) lies inside or on an obstacle"):
        g.validate_query((1.5, 0.5), (0.5, 1.5))


def test_goal_in_obstacle():
    g = GridMap.from_array([[0, 1], [0, 0]])
    with pytest.raises(ValueError, match=r"^goal .* obstacle"):
        g.validate_query((0.5, 0.5), (1.2, 0.7))


def test_start_off_map():
    g = GridMap.from_array([[0, 0], [0, 0]])
    with pytest.raises(ValueError, match=r"start \(-1, 0\.5\) is off the map"):
        g.validate_query((-1, 0.5), (1.5, 1.5))


def test_goal_off_map():
    g = GridMap.from_array([[0, 0], [0, 0]])
    with pytest.raises(ValueError, match=r"goal \(1\.5, 9\) is off the map"):
        g.validate_query((0.5, 0.5), (1.5, 9))


def test_point_on_obstacle_edge_is_rejected():
    g = GridMap.from_array([[0, 1], [0, 0]])
    with pytest.raises(ValueError, match="obstacle"):
        g.check_point((1.0, 0.5), "start")  # on the obstacle's left edge


def test_point_too_close_for_clearance():
    g = GridMap.from_array([[0, 1], [0, 0]])
    with pytest.raises(ValueError, match="clearance"):
        g.check_point((0.5, 0.5), "start", clearance=0.5)


def test_unreachable_goal():
    g = GridMap.from_array([[0, 1, 0], [0, 1, 0]])
    assert not g.is_reachable((0.5, 0.5), (2.5, 0.5))
    with pytest.raises(ValueError, match=r"goal \(2\.5, 0\.5\) is not reachable from start"):
        g.check_reachable((0.5, 0.5), (2.5, 0.5))


def test_corner_touching_cells_are_not_connected():
    # free cells (0,0) and (1,1) share only a corner; the other two are obstacles
    g = GridMap.from_array([[0, 1], [1, 0]])
    assert not g.is_reachable((0.5, 0.5), (1.5, 1.5))


def test_non_binary_occupancy():
    with pytest.raises(ValueError, match="only 0"):
        GridMap.from_array([[0, 2]])


def test_bad_point_value():
    g = GridMap.from_array([[0, 0]])
    with pytest.raises(ValueError, match="finite"):
        g.check_point((np.nan, 0.5), "start")


def test_unknown_map_name():
    with pytest.raises(ValueError, match="unknown map 'nope'"):
        get_map("nope")


# ------------------------------------------------------------------ built-ins and helpers
def test_builtins():
    maps = builtin_maps()
    assert set(maps) == {"paper20", "rooms30", "ward200"}
    p = maps["paper20"]
    assert p.shape == (20, 20) and p.start == (0.5, 0.5) and p.goal == (19.5, 19.5)
    assert p.is_reachable()
    r = maps["rooms30"]
    assert r.shape == (30, 30) and r.is_reachable()
    assert r.start[0] < 5 and r.start[1] < 5 and r.goal[0] > 25 and r.goal[1] > 25


def test_merge_rectangles_cover_exactly():
    rng = np.random.default_rng(3)
    for _ in range(20):
        occ = (rng.random((9, 11)) < 0.4).astype(np.int8)
        rects = merge_rectangles(occ)
        cover = np.zeros_like(occ)
        for x0, y0, x1, y1 in rects.astype(int):
            assert (cover[y0:y1, x0:x1] == 0).all()  # disjoint
            cover[y0:y1, x0:x1] = 1
        assert (cover == occ).all()
        assert len(rects) <= occ.sum()


def test_boxes_include_border():
    g = GridMap.from_array(np.zeros((3, 4), dtype=int))
    assert len(g.boxes) == 4 and len(g.obstacle_rects) == 0


def test_inflate_by_radius():
    occ = np.zeros((7, 7), dtype=int)
    occ[3, 3] = 1
    g = GridMap.from_array(occ)
    g1 = g.inflate(0.6)  # centres at distance 0.5 are blocked, diagonal ones (0.707) are not
    assert g1.occupancy[3, 2] == 1 and g1.occupancy[2, 3] == 1
    assert g1.occupancy[2, 2] == 0
    g2 = g.inflate(0.8)
    assert g2.occupancy[2, 2] == 1 and g2.occupancy[3, 1] == 0
    # the border counts as an obstacle: every edge cell's centre is 0.5 from the border
    assert g1.occupancy[0].all() and g1.occupancy[:, -1].all()
    assert g.inflate(0) is g


def test_pickle_and_equality():
    g = builtin_maps()["paper20"]
    h = pickle.loads(pickle.dumps(g))
    assert h == g and h.content_hash() == g.content_hash()
    assert (h.boxes == g.boxes).all()
    assert g.replace(goal=(18.5, 19.5)) != g


def test_occupancy_is_read_only():
    g = GridMap.from_array(np.zeros((2, 2), dtype=int))
    with pytest.raises(ValueError):
        g.occupancy[0, 0] = 1


def test_to_text_round_trip():
    g = builtin_maps()["rooms30"]
    assert parse_text_map(g.to_text()) == g


@pytest.mark.parametrize("gen", [random_blocks, rooms, maze])
def test_generators_are_seeded_and_reachable(gen):
    a = gen(rng=np.random.default_rng(5))
    b = gen(rng=np.random.default_rng(5))
    c = gen(rng=np.random.default_rng(6))
    assert a == b
    assert a != c
    assert a.is_reachable()


def test_random_blocks_density():
    g = random_blocks(30, 30, density=0.3, rng=np.random.default_rng(1))
    assert 0.3 <= g.occupancy.mean() < 0.45


def test_random_blocks_on_a_map_narrower_than_a_block():
    g = random_blocks(3, 2, density=0.3, rng=np.random.default_rng(0),
                      start=(0.5, 0.5), goal=(1.5, 2.5))
    assert g.shape == (3, 2)


def test_random_query_is_reachable_and_far():
    g = builtin_maps()["rooms30"]
    rng = np.random.default_rng(0)
    for _ in range(20):
        s, t = random_query(g, rng)
        assert g.is_reachable(s, t)
        assert np.hypot(s[0] - t[0], s[1] - t[1]) >= np.hypot(30, 30) / 3


# ------------------------------------------------------------------ MovingAI scenarios
SCEN_MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n.@..\n....\n"


def _scen_line(*cols) -> str:
    return "\t".join(str(c) for c in cols)


def test_scen_reads_tabs_a_map_name_with_a_space_and_the_bucket(tmp_path):
    lines = ["version 1", _scen_line(3, "maps/my room.map", 4, 3, 0, 0, 3, 2, 3.8284),
             _scen_line(7, "maps/my room.map", 4, 3, 3, 0, 0, 2, 3.8284)]
    p = write(tmp_path, "x.scen", "\n".join(lines) + "\n")
    grid = parse_movingai_map(SCEN_MAP, source="my room.map")
    a, b = load_scen(p, grid)
    assert (a.bucket, b.bucket) == (3, 7) and a.map_name == "maps/my room.map"
    assert a.start == (0.5, 0.5) and b.start == (3.5, 0.5) and b.goal == (0.5, 2.5)
    # the older space-separated files: accepted when they split into exactly nine fields
    q = write(tmp_path, "y.scen", "version 1\n0 a.map 4 3 0 0 3 2 3.8\n")
    assert load_scen(q)[0].goal == (3.5, 2.5)


@pytest.mark.parametrize("line, column, match", [
    (_scen_line(0, "maps/my room.map", 4, 3, 0, 0, 3, 2), None, "expected 9 tab-separated"),
    ("0 maps/my room.map 4 3 0 0 3 2 3.8", None, "expected 9 tab-separated"),
    (_scen_line("x", "a.map", 4, 3, 0, 0, 3, 2, 1.0), 1, "bucket must be an integer"),
    (_scen_line(-1, "a.map", 4, 3, 0, 0, 3, 2, 1.0), 1, r"bucket -1 is not >= 0"),
    (_scen_line(0, " ", 4, 3, 0, 0, 3, 2, 1.0), 2, "map is empty"),
    (_scen_line(0, "a.map", 0, 3, 0, 0, 3, 2, 1.0), 3, "width 0 is not >= 1"),
    (_scen_line(0, "a.map", 4, "3.5", 0, 0, 3, 2, 1.0), 4, "height must be an integer"),
    (_scen_line(0, "a.map", 4, 3, 4, 0, 3, 2, 1.0), 5, r"start x 4 is not in \[0, 3\]"),
    (_scen_line(0, "a.map", 4, 3, 0, "1.5", 3, 2, 1.0), 6, "start y must be an integer"),
    (_scen_line(0, "a.map", 4, 3, 0, 0, -1, 2, 1.0), 7, r"goal x -1 is not in \[0, 3\]"),
    (_scen_line(0, "a.map", 4, 3, 0, 0, 3, 3, 1.0), 8, r"goal y 3 is not in \[0, 2\]"),
    (_scen_line(0, "a.map", 4, 3, 0, 0, 3, 2, "nan"), 9, "optimal length must be a finite"),
    (_scen_line(0, "a.map", 4, 3, 0, 0, 3, 2, "-2"), 9, "optimal length must be a finite"),
    (_scen_line(0, "a.map", 4, 3, 0, 0, 3, 2, "long"), 9, "optimal length must be a finite"),
])
def test_scen_faults_name_their_line_and_column(tmp_path, line, column, match):
    p = write(tmp_path, "x.scen", f"version 1\n{_scen_line(0, 'a.map', 4, 3, 0, 0, 3, 2, 1)}\n"
                                  f"{line}\n")
    with pytest.raises(MapFormatError, match=match) as e:
        load_scen(p)
    assert (e.value.line, e.value.column) == (3, column)
    assert str(p) in str(e.value) and "line 3" in str(e.value)


@pytest.mark.parametrize("line, column, match", [
    (_scen_line(0, "maps/other.map", 4, 3, 0, 0, 3, 2, 1.0), 2, "is not this map"),
    (_scen_line(0, "maps/a.map", 5, 3, 0, 0, 3, 2, 1.0), 3, "5 x 3 is not the map's 4 x 3"),
    (_scen_line(0, "maps/a.map", 4, 3, 1, 1, 3, 2, 1.0), 5, r"start cell \(1, 1\) is blocked"),
    (_scen_line(0, "maps/a.map", 4, 3, 0, 0, 1, 1, 1.0), 7, r"goal cell \(1, 1\) is blocked"),
])
def test_scen_is_checked_against_its_map(tmp_path, line, column, match):
    grid = parse_movingai_map(SCEN_MAP, source="a.map")
    p = write(tmp_path, "x.scen", f"version 1\n{line}\n")
    load_scen(p)  # well-formed on its own
    with pytest.raises(MapFormatError, match=match) as e:
        load_scen(p, grid)
    assert (e.value.line, e.value.column) == (2, column)
