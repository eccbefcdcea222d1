"""ROS map_server maps (YAML + PGM/PNG), map-frame poses, downsampling, loader fuzzing and
the input checks of the map module (issue 11 items 6, 8, 10)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from disinfect_env.maps import (
    GridMap,
    MapFormatError,
    builtin_maps,
    load_map,
    load_ros_map,
    load_scen,
    parse_movingai_map,
    parse_text_map,
    save_ros_map,
    ward,
)

YAML = ("image: {image}\nresolution: {res}\norigin: [{ox}, {oy}, {yaw}]\nnegate: {neg}\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}")


def write_map(tmp_path, pix: np.ndarray, *, res=0.05, origin=(-1.0, 2.0, 0.0), neg=0,
              extra="", name="m.pgm"):
    Image.fromarray(pix.astype(np.uint8)).save(tmp_path / name)
    y = tmp_path / "m.yaml"
    y.write_text(YAML.format(image=name, res=res, ox=origin[0], oy=origin[1], yaw=origin[2],
                             neg=neg, extra=extra))
    return y


def test_round_trip_known_cells(tmp_path):
    occ = np.zeros((5, 7), dtype=np.int8)
    occ[0, :] = 1
    occ[2, 3] = 1
    occ[4, 6] = 1
    g = GridMap.from_array(occ, cell_size=0.05, origin=(1.5, -2.0, 0.25))
    y = save_ros_map(g, tmp_path / "room.yaml")
    h = load_map(y)
    assert np.array_equal(h.occupancy, occ)
    assert h.cell_size == 0.05 and h.origin == (1.5, -2.0, 0.25)
    assert h.name == "room"


def test_trinary_thresholds_unknown_and_negate(tmp_path):
    # 0 black = occupied, 254 white = free, 205 grey = unknown (map_server's trinary output)
    pix = np.array([[0, 254, 205], [100, 30, 250]])
    y = write_map(tmp_path, pix)
    # p = (255 - v) / 255: 0 -> 1.0 occ; 254 -> 0.004 free; 205 -> 0.196 unknown (not <);
    # 100 -> 0.61 unknown; 30 -> 0.88 occ; 250 -> 0.02 free
    assert load_map(y).occupancy.tolist() == [[1, 0, 1], [1, 1, 0]]
    assert load_map(y, unknown="free").occupancy.tolist() == [[1, 0, 0], [0, 1, 0]]
    y = write_map(tmp_path, pix, neg=1)
    # negate: p = v / 255: 0 free, 254 occ, 205 (0.80) occ, 100 unknown, 30 free, 250 occ
    assert load_map(y, unknown="free").occupancy.tolist() == [[0, 1, 1], [0, 0, 1]]


def test_raw_mode_and_alpha(tmp_path):
    pix = np.array([[0, 100, 255, 50]])
    y = write_map(tmp_path, pix, extra="mode: raw\n")
    assert load_map(y, unknown="free").occupancy.tolist() == [[0, 1, 0, 0]]
    assert load_map(y).occupancy.tolist() == [[0, 1, 1, 1]]
    rgba = np.zeros((1, 2, 4), dtype=np.uint8)
    rgba[..., :3] = 254
    rgba[0, 0, 3] = 255
    rgba[0, 1, 3] = 0  # transparent: unknown
    Image.fromarray(rgba).save(tmp_path / "a.png")
    y = tmp_path / "a.yaml"
    y.write_text("image: a.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    assert load_map(y).occupancy.tolist() == [[0, 1]]
    assert load_map(y, unknown="free").occupancy.tolist() == [[0, 0]]


def test_image_row_zero_is_row_zero_and_map_frame(tmp_path):
    pix = np.full((4, 6), 254)
    pix[0, 5] = 0  # top-right pixel
    y = write_map(tmp_path, pix, res=0.5, origin=(10.0, 20.0, 0.0))
    g = load_map(y)
    assert g.occupancy[0, 5] == 1 and g.occupancy.sum() == 1
    # the centre of image pixel (row 0, col 5) is world (5.5, 0.5); in the ROS frame the
    # image's lower-left corner is the origin and y points up the image
    m = g.to_map_frame((5.5, 0.5))
    assert m == pytest.approx((10.0 + 5.5 * 0.5, 20.0 + 3.5 * 0.5))
    pts = np.array([[0.25, 3.0], [5.5, 0.5]])
    assert g.from_map_frame(g.to_map_frame(pts)) == pytest.approx(pts)
    r = g.replace(origin=(1.0, 2.0, math.pi / 2))
    assert r.to_map_frame((0.0, 4.0)) == pytest.approx((1.0, 2.0))  # lower-left corner
    assert r.to_map_frame((2.0, 4.0)) == pytest.approx((1.0, 3.0))  # +x of the image = +y


def test_downsampling_blocks_a_coarse_cell_if_any_source_cell_is(tmp_path):
    rng = np.random.default_rng(0)
    occ = (rng.random((9, 10)) < 0.1).astype(np.int8)
    g = GridMap.from_array(occ, cell_size=0.05, origin=(0.0, 0.0, 0.0))
    y = save_ros_map(g, tmp_path / "d.yaml")
    with pytest.warns(UserWarning, match="split"):  # 10 % random obstacles: some region splits
        d = load_map(y, downsample=2)
    assert d.shape == (5, 5) and d.cell_size == pytest.approx(0.1)
    for r in range(5):
        for c in range(5):
            block = occ[2 * r:2 * r + 2, 2 * c:2 * c + 2]
            padded = block.shape != (2, 2)  # the last row block is half outside: blocked
            assert d.occupancy[r, c] == int(padded or block.any())
    # the same physical point in the map frame before and after downsampling
    assert d.to_map_frame((2.0, 2.0)) == pytest.approx(g.to_map_frame((4.0, 4.0)))
    assert load_map(y, downsample=1) == g.replace(name="d")


def _two_rooms_with_a_door(door_px: int) -> np.ndarray:
    """Two 8 x 8 rooms (0.05 m pixels) side by side, a 1-pixel wall between them with a door
    ``door_px`` pixels wide, a 1-pixel outer wall."""
    occ = np.zeros((10, 19), dtype=np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1
    occ[:, 9] = 1
    occ[4:4 + door_px, 9] = 0
    return occ


def test_downsample_rule_any_closes_a_narrow_door_and_says_so(tmp_path):
    from scipy import ndimage

    g = GridMap.from_array(_two_rooms_with_a_door(1), cell_size=0.05)
    y = save_ros_map(g, tmp_path / "b.yaml")
    assert ndimage.label(load_map(y).occupancy == 0)[1] == 1  # one free region at 0.05 m
    with pytest.warns(UserWarning, match=r"split 1 connected free region"):
        anyr = load_map(y, downsample=2)
    assert ndimage.label(anyr.occupancy == 0)[1] == 2  # the door closed
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        major = load_map(y, downsample=2, downsample_rule="majority")
    assert ndimage.label(major.occupancy == 0)[1] == 1  # the door stays open
    # majority: blocked where at least half of the 2 x 2 pixels are
    blocks = np.ones((10, 20), dtype=np.int8)
    blocks[:, :19] = g.occupancy
    half = blocks.reshape(5, 2, 10, 2).sum(axis=(1, 3)) >= 2
    assert np.array_equal(major.occupancy, half.astype(np.int8))
    with pytest.raises(ValueError, match="downsample_rule must be one of"):
        load_map(y, downsample=2, downsample_rule="most")
    with pytest.raises(ValueError, match="ROS"):
        load_map(tmp_path / "b.pgm", downsample_rule="majority")


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("resolution: 0.05\norigin: [0, 0, 0]\n", "'image'"),
        ("image: m.pgm\norigin: [0, 0, 0]\n", "'resolution'"),
        ("image: m.pgm\nresolution: 0.05\n", "'origin'"),
        ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "'resolution'"),
        ("image: m.pgm\nresolution: abc\norigin: [0, 0, 0]\n", "'resolution'"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0]\n", "'origin'"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, a, 0]\n", "'origin'"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 2\n", "'negate'"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 1.5\n",
         "'occupied_thresh'"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nfree_thresh: 0.9\n",
         "'free_thresh'"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nmode: fancy\n", "'mode'"),
        ("image: nope.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n", "'image'"),
        ("image: [1]\nresolution: 0.05\norigin: [0, 0, 0]\n", "'image'"),
        ("- a\n- b\n", "mapping"),
        ("image: [unclosed\n", "YAML"),
    ],
)
def test_each_yaml_error_names_file_and_key(tmp_path, text, key):
    Image.fromarray(np.full((2, 2), 254, dtype=np.uint8)).save(tmp_path / "m.pgm")
    y = tmp_path / "bad.yaml"
    y.write_text(text)
    with pytest.raises(MapFormatError, match=key) as e:
        load_map(y)
    assert str(y) in str(e.value)


def test_image_that_is_not_an_image(tmp_path):
    (tmp_path / "m.pgm").write_bytes(b"not an image at all")
    y = tmp_path / "m.yaml"
    y.write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFormatError, match="'image'"):
        load_map(y)


def test_bad_options(tmp_path):
    y = save_ros_map(GridMap.from_array(np.zeros((2, 2))), tmp_path / "o.yaml")
    with pytest.raises(ValueError, match="unknown"):
        load_ros_map(y, unknown="maybe")
    with pytest.raises(ValueError, match="downsample"):
        load_ros_map(y, downsample=0)
    with pytest.raises(ValueError, match="cell_size"):
        load_map(y, cell_size=0.1)
    t = tmp_path / "t.txt"
    t.write_text("..\n")
    with pytest.raises(ValueError, match="ROS"):
        load_map(t, downsample=2)


# ------------------------------------------------------------------ issue 11: items 6, 8, 10
@pytest.mark.parametrize("suffix", [".txt", ".map", ".yaml"])
def test_non_utf8_map_file_is_a_map_format_error(tmp_path, suffix):
    p = tmp_path / f"x{suffix}"
    p.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(MapFormatError, match="UTF-8") as e:
        load_map(p)
    assert str(p) in str(e.value)


def test_non_utf8_scen_file(tmp_path):
    p = tmp_path / "x.scen"
    p.write_bytes(b"version 1\n\xff\xff")
    with pytest.raises(MapFormatError, match="UTF-8"):
        load_scen(p)


@pytest.mark.parametrize("radius", [100, 1e5, 9.5])
def test_inflation_radius_checked_against_the_map_at_once(radius):
    g = builtin_maps()["paper20"]
    with pytest.raises(ValueError, match="blocks every cell"):
        g.inflate(radius)
    e = GridMap.from_array(np.zeros((20, 20)))  # centre cells are 9.5 from the border
    assert e.inflate(9.4).occupancy.sum() == 20 * 20 - 4


@pytest.mark.parametrize("bad", ["1", None, [1]])
def test_numbers_where_numbers_are_expected(bad):
    with pytest.raises(TypeError, match="cell_size"):
        GridMap.from_array(np.zeros((2, 2)), cell_size=bad)
    with pytest.raises(TypeError, match="radius"):
        builtin_maps()["paper20"].inflate(bad)


def test_ragged_and_bytes_inputs_name_the_argument():
    with pytest.raises(ValueError, match="occupancy"):
        GridMap.from_array([[0, 1], [0]])
    with pytest.raises(ValueError, match="occupancy"):
        GridMap.from_array([["a", "b"]])
    with pytest.raises(TypeError, match="text"):
        parse_text_map(b"..\n")
    with pytest.raises(TypeError, match="text"):
        parse_movingai_map(b"type octile")


def test_planner_inputs_name_the_argument():
    from agents import make_planner

    with pytest.raises(TypeError, match="clearance"):
        make_planner("dijkstra", clearance="abc")
    with pytest.raises(TypeError, match="clearance"):
        make_planner("astar", clearance=None)
    with pytest.raises(TypeError, match="grid must be a GridMap"):
        make_planner("dijkstra").plan(np.zeros((3, 3)))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                    HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=300), suffix=st.sampled_from([".txt", ".map", ".yaml", ".scen"]))
def test_fuzz_map_loaders(tmp_path, data, suffix):
    """Arbitrary bytes in: a MapFormatError or a valid map out, nothing else."""
    p = tmp_path / f"f{suffix}"
    p.write_bytes(data)
    try:
        out = load_scen(p) if suffix == ".scen" else load_map(p)
    except MapFormatError:
        return
    if suffix == ".scen":
        assert isinstance(out, list) and out
    else:
        assert isinstance(out, GridMap) and set(np.unique(out.occupancy)) <= {0, 1}


# ------------------------------------------------------------------ ward generator
def test_ward_is_seeded_deterministic_and_navigable():
    a = ward(200, 200, rng=np.random.default_rng(3))
    b = ward(200, 200, rng=np.random.default_rng(3))
    c = ward(200, 200, rng=np.random.default_rng(4))
    assert a == b and a != c
    assert a.cell_size == 0.1 and a.is_reachable()
    # reachable for the default robot: 0.3 m body (the env's inflation) and 0.4 m clearance
    assert a.inflate(3.0).is_reachable(a.start, a.goal)
    assert a.inflate(4.0).is_reachable(a.start, a.goal)
    # corridor with rooms either side: the middle rows are free along most of the width
    mid = a.occupancy[95:105, 2:-2]
    assert mid.mean() < 0.2
    with pytest.raises(ValueError, match="ward needs"):
        ward(40, 40)


def test_ward200_builtin_is_the_seeded_generator():
    w = builtin_maps()["ward200"]
    g = ward(200, 200, rng=np.random.default_rng(0))
    assert w == g and w.shape == (200, 200) and w.cell_size == 0.1 and w.name == "ward200"


def test_config_map_tables_take_downsample_and_its_rule(tmp_path):
    from experiments.config import ConfigError, config_from_dict
    from experiments.suite import resolve_map

    g = GridMap.from_array(_two_rooms_with_a_door(1), cell_size=0.05)
    y = save_ros_map(g, tmp_path / "b.yaml")
    # a ROS map has no start or goal: the room mission takes it as it is
    base = {"seeds": [0], "methods": ["conroy"], "mission": "room"}
    cfg = config_from_dict({**base, "maps": [{"path": str(y), "downsample": 2,
                                              "downsample_rule": "majority"}]}, base_dir=tmp_path)
    (entry,) = cfg.maps
    grid = resolve_map(entry.spec)
    assert grid.shape == (5, 10) and grid.cell_size == pytest.approx(0.1)
    assert entry.map_hash == load_map(y, downsample=2,
                                      downsample_rule="majority").content_hash()
    with pytest.raises(ConfigError, match=r"maps\[0\]: downsample_rule must be one of"):
        config_from_dict({**base, "maps": [{"path": str(y), "downsample": 2,
                                            "downsample_rule": "most"}]})
