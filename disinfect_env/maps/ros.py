"""ROS ``map_server`` maps: a YAML file (``image``, ``resolution``, ``origin``, ``negate``,
``occupied_thresh``, ``free_thresh``, ``mode``) beside a PGM/PNG image. :func:`load_ros_map`
reads one (with its YAML and image helpers), :func:`save_ros_map` writes one. Image row 0
(the top row) is occupancy row 0.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

from disinfect_env.maps.grid import GridMap, MapFormatError, _as_origin
from disinfect_env.maps.text import _read_text, check_map_file

_ROS_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
_ROS_MODES = ("trinary", "scale", "raw")
#: when a merged cell of a downsampled map is blocked (:func:`load_ros_map`)
DOWNSAMPLE_RULES = ("any", "majority")
#: accepted ``resolution`` (m per pixel): 0.1 mm to 100 m
RESOLUTION_RANGE = (1e-4, 100.0)


def load_ros_map(
    path: str | os.PathLike, *, unknown: str = "obstacle", downsample: int = 1,
    downsample_rule: str = "any",
) -> GridMap:
    """Load a ROS ``map_server`` map: a YAML file and the PGM/PNG image it names.

    Keys (after the ROS map_server documentation): ``image`` (path, relative to the YAML
    file), ``resolution`` (m per pixel, in [1e-4, 100]; numbers are read as YAML 1.2, so ``5e-2``
    is a float), ``origin`` ([x, y, yaw]: pose of the image's
    lower-left pixel corner in the map frame) are required; ``negate`` (0/1, default 0),
    ``occupied_thresh`` (default 0.65), ``free_thresh`` (default 0.196, below
    occupied_thresh) and ``mode`` (``trinary`` default, ``scale`` or ``raw``) are optional;
    other keys are ignored. A colour image is averaged to grey.

    Cell classes, with v the pixel value in 0..255:

    * trinary and scale: p = (255 - v) / 255 (p = v / 255 if ``negate``); p > occupied_thresh
      is an obstacle, p < free_thresh free, anything else unknown; a transparent pixel
      (alpha 0) is unknown. (``scale`` differs from ``trinary`` in ROS only by the
      probabilities it gives the unknown band; a binary grid keeps the band unknown.)
    * raw: v is the occupancy in percent; v = 255 unknown, v >= 100 occupied_thresh obstacle,
      v <= 100 free_thresh free, else unknown.

    ``unknown`` = ``"obstacle"`` (default: a robot does not drive into unmapped space) or
    ``"free"``. ``downsample`` = f >= 1 merges f x f pixels into one cell (a partial block at
    the right/bottom edge is padded with obstacles); the cell size becomes f * resolution.
    ``downsample_rule`` says when a merged cell is blocked: ``"any"`` (default, safe: if any
    of its pixels is; narrow doors may close) or ``"majority"`` (if at least half of them
    are; keeps doors about one coarse cell wide open, but a wall thinner than half a coarse
    cell may vanish: check the result). A
    ``UserWarning`` names how many connected free regions of the image the downsampling
    split into several, since a start and goal in one of them may no longer connect. The
    YAML ``origin`` is kept (adjusted for padding) so
    :meth:`GridMap.to_map_frame` reports poses in the map frame. Image row 0 (top) is
    occupancy row 0 (docs/design.md "Coordinates and map files"). Every problem is a
    :class:`MapFormatError` naming the file and the key.
    """
    if unknown not in ("obstacle", "free"):
        raise ValueError(f"unknown must be 'obstacle' or 'free', got {unknown!r}")
    if downsample_rule not in DOWNSAMPLE_RULES:
        raise ValueError(f"downsample_rule must be one of {', '.join(map(repr, DOWNSAMPLE_RULES))}"
                         f", got {downsample_rule!r}")
    if isinstance(downsample, bool) or not isinstance(downsample, int | np.integer) or (
        downsample < 1
    ):
        raise ValueError(f"downsample must be an integer >= 1, got {downsample!r}")
    p = Path(path)
    meta = _read_ros_yaml(p)
    src = str(p)

    def bad(key: str, msg: str) -> MapFormatError:
        return MapFormatError(src, None, None, f"key '{key}': {msg}")

    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapFormatError(src, None, None, f"missing required key '{key}'")
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise bad("image", f"must be a file name, got {image!r}")

    def num(key: str, default: float | None = None) -> float:
        v = meta.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise bad(key, f"must be a finite number, got {v!r}")
        return float(v)

    res = num("resolution")
    if not RESOLUTION_RANGE[0] <= res <= RESOLUTION_RANGE[1]:
        raise bad("resolution", f"must be in [{RESOLUTION_RANGE[0]:g}, "
                  f"{RESOLUTION_RANGE[1]:g}] m per pixel, got {res:g}")
    try:
        origin = _as_origin(meta["origin"], "origin")
    except ValueError as e:
        raise bad("origin", str(e).removeprefix("origin ")) from None
    negate = meta.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise bad("negate", f"must be 0 or 1, got {negate!r}")
    occ_t = num("occupied_thresh", 0.65)
    free_t = num("free_thresh", 0.196)
    for key, v in (("occupied_thresh", occ_t), ("free_thresh", free_t)):
        if not 0.0 <= v <= 1.0:
            raise bad(key, f"must be in [0, 1], got {v:g}")
    if not free_t < occ_t:
        raise bad("free_thresh", f"must be below occupied_thresh ({free_t:g} >= {occ_t:g})")
    mode = meta.get("mode", "trinary")
    if mode not in _ROS_MODES:
        raise bad("mode", f"must be one of {', '.join(_ROS_MODES)}, got {mode!r}")

    img_path = Path(image) if Path(image).is_absolute() else p.parent / image
    value, alpha = _read_image(img_path, src)
    if mode == "raw":
        unk = value == 255
        blocked = ~unk & (value >= 100.0 * occ_t)
        free = ~unk & (value <= 100.0 * free_t)
    else:
        prob = value / 255.0 if negate else (255.0 - value) / 255.0
        blocked = prob > occ_t
        free = prob < free_t
        if alpha is not None:
            transparent = alpha == 0
            blocked &= ~transparent
            free &= ~transparent
    unknown_cells = ~(blocked | free)
    occ = blocked | (unknown_cells if unknown == "obstacle" else False)
    h_src = occ.shape[0]
    f = int(downsample)
    if f > 1:
        hc, wc = -(-occ.shape[0] // f), -(-occ.shape[1] // f)
        padded = np.ones((hc * f, wc * f), dtype=bool)
        padded[: occ.shape[0], : occ.shape[1]] = occ
        fine = padded
        blocks = padded.reshape(hc, f, wc, f)
        if downsample_rule == "any":
            occ = blocks.any(axis=(1, 3))
        else:
            occ = 2 * blocks.sum(axis=(1, 3)) >= f * f
        split = _split_regions(fine, occ, f)
        if split:
            import warnings

            warnings.warn(f"{src}: downsampling by {f} (rule {downsample_rule!r}) split {split} "
                          "connected free region(s) of the image into several: a start and "
                          "goal that were connected may not be (downsample_rule=\"majority\" "
                          "or a smaller factor keeps narrow passages open)", UserWarning,
                          stacklevel=2)
        # the padded rows lie below the image's bottom row: move the origin down to them
        drop = (hc * f - h_src) * res
        ox, oy, yaw = origin
        origin = (ox + math.sin(yaw) * drop, oy - math.cos(yaw) * drop, yaw)
    return GridMap(occ.astype(np.int8), None, None, res * f, p.stem, origin)


def _split_regions(fine: np.ndarray, coarse: np.ndarray, f: int) -> int:
    """How many 4-connected free regions of ``fine`` (True = blocked) meet two or more
    4-connected free regions of ``coarse`` (its f x f downsampling); a coarse free cell
    belongs to the fine regions of its free pixels."""
    from scipy import ndimage

    fine_lab, _ = ndimage.label(~fine)
    coarse_lab, n = ndimage.label(~coarse)
    if n < 2:
        return 0
    per_pixel = np.repeat(np.repeat(coarse_lab, f, axis=0), f, axis=1)[: fine.shape[0],
                                                                        : fine.shape[1]]
    both = (fine_lab > 0) & (per_pixel > 0)
    pairs = np.unique(np.stack([fine_lab[both], per_pixel[both]]), axis=1)
    _, counts = np.unique(pairs[0], return_counts=True)
    return int((counts > 1).sum())


#: YAML 1.2 core-schema floats (``5e-2``, ``1e3``, ``.5``), which PyYAML's YAML 1.1
#: resolver reads as strings unless they have a dot and a signed exponent
_YAML12_FLOAT = re.compile(
    r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$|^[-+]?\.(inf|Inf|INF)$"
    r"|^\.(nan|NaN|NAN)$")


def _yaml12_loader(yaml):
    """PyYAML's SafeLoader that also reads YAML 1.2 floats as floats (ROS's map_server, a
    yaml-cpp reader, accepts ``resolution: 5e-2``); integers stay integers."""

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_implicit_resolver("tag:yaml.org,2002:float", _YAML12_FLOAT,
                                 list("-+0123456789."))
    # integers keep their tag: the int resolver of SafeLoader is consulted first for them
    Loader.yaml_implicit_resolvers = {
        k: sorted(v, key=lambda r: r[0] != "tag:yaml.org,2002:int")
        for k, v in Loader.yaml_implicit_resolvers.items()}
    return Loader


def _read_ros_yaml(p: Path) -> dict:
    text = _read_text(p)
    try:
        import yaml
    except ImportError as e:  # pragma: no cover - a declared dependency
        raise ImportError("ROS maps need PyYAML (pip install pyyaml)") from e
    try:
        meta = yaml.load(text, Loader=_yaml12_loader(yaml))  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = None if mark is None else mark.line + 1
        col = None if mark is None else mark.column + 1
        problem = getattr(e, "problem", None) or "invalid YAML"
        raise MapFormatError(str(p), line, col, f"not valid YAML: {problem}") from None
    if not isinstance(meta, dict):
        raise MapFormatError(str(p), None, None,
                             f"a ROS map YAML must be a mapping of keys, got {type(meta).__name__}")
    return meta


def _read_image(img_path: Path, src: str) -> tuple[np.ndarray, np.ndarray | None]:
    """(grey value float64 in 0..255, alpha or None) of a PGM/PNG image."""
    from PIL import Image, UnidentifiedImageError

    if not img_path.exists():
        raise MapFormatError(src, None, None, f"key 'image': no such file {str(img_path)!r}")
    check_map_file(img_path, "the image of key 'image'")
    try:
        with Image.open(img_path) as im:
            from disinfect_env.limits import MAX_MAP_CELLS

            if im.size[0] * im.size[1] > MAX_MAP_CELLS:
                raise MapFormatError(src, None, None, f"key 'image': {im.size[0]} x "
                                     f"{im.size[1]} pixels, more than the cap of "
                                     f"{MAX_MAP_CELLS} cells (disinfect_env.limits)")
            im.load()
            mode = im.mode
            if mode in ("1", "L", "P", "RGB", "LA", "RGBA", "PA"):
                if mode in ("1", "P"):
                    im = im.convert("RGBA" if "transparency" in im.info else "L")
                    mode = im.mode
                a = np.asarray(im)
                alpha = None
                if mode in ("LA", "RGBA", "PA"):
                    alpha = a[..., -1]
                    a = a[..., :-1]
                if a.ndim == 3:
                    a = a.astype(np.float64).mean(axis=2)
                return np.asarray(a, dtype=np.float64), alpha
            raise MapFormatError(
                src, None, None, f"key 'image': unsupported image mode {mode!r} of {img_path}"
                " (8-bit grey or colour PGM/PNG expected)"
            )
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as e:
        if isinstance(e, MapFormatError):
            raise
        raise MapFormatError(
            src, None, None, f"key 'image': cannot read {str(img_path)!r} as an image ({e})"
        ) from None


def save_ros_map(grid: GridMap, yaml_path: str | os.PathLike, image: str | None = None) -> Path:
    """Write ``grid`` as a ROS map (trinary PGM: 0 obstacle, 254 free) and its YAML file.

    Returns the YAML path. The resolution is ``grid.cell_size`` and the origin
    ``grid.origin`` (0, 0, 0 if None); :func:`load_ros_map` reads it back unchanged.
    """
    from PIL import Image

    yp = Path(yaml_path)
    image = image or yp.with_suffix(".pgm").name
    import io

    from disinfect_env.files import write_bytes_atomic, write_text_atomic

    pix = np.where(grid.occupancy == 1, 0, 254).astype(np.uint8)
    buf = io.BytesIO()
    fmt = Image.registered_extensions().get(Path(image).suffix.lower(), "PNG")
    Image.fromarray(pix).save(buf, format=fmt)
    write_bytes_atomic(yp.parent / image, buf.getvalue())
    ox, oy, yaw = grid.origin if grid.origin is not None else (0.0, 0.0, 0.0)
    write_text_atomic(
        yp,
        f"image: {image}\nresolution: {grid.cell_size!r}\norigin: [{ox!r}, {oy!r}, {yaw!r}]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n"
    )
    return yp
