"""The text map format (``.txt``: one row per line, ``0``/``.`` free, ``1``/``#``/``@``
obstacle, ``S`` start, ``T`` target; see :mod:`disinfect_env.maps`): :func:`parse_text_map`,
and the UTF-8 file reading that every loader shares.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from disinfect_env.maps.grid import GridMap, MapFormatError

_FREE = {"0", "."}
_BLOCKED = {"1", "#", "@"}


def parse_text_map(text: str, source: str = "<string>", cell_size: float = 1.0) -> GridMap:
    """Parse the text format (see module docstring)."""
    if not isinstance(text, str):
        raise TypeError(
            f"text must be a str, got {type(text).__name__}"
            + (" (decode it first, e.g. data.decode('utf-8'))" if isinstance(text, bytes) else "")
        )
    rows: list[list[int]] = []
    starts: list[tuple[int, int, int, int]] = []  # (row, col, line, column)
    goals: list[tuple[int, int, int, int]] = []
    width = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip("\r\n")
        if not line.strip():
            continue
        cells: list[tuple[str, int]] = []  # (char, 1-based column)
        sep = "," if "," in line else (" " if " " in line.strip() else None)
        if sep is None:
            stripped = line.rstrip()
            lead = len(stripped) - len(stripped.lstrip())
            if lead:
                raise MapFormatError(source, lineno, 1, "leading white space in a row")
            cells = [(ch, i + 1) for i, ch in enumerate(stripped)]
        else:
            col = 1
            tokens = line.rstrip().split(sep)
            for tok in tokens:
                t = tok.strip() if sep == "," else tok
                if len(t) != 1:
                    what = "an empty cell" if not t else f"{t!r} (one character per cell)"
                    raise MapFormatError(source, lineno, col, f"expected one cell, found {what}")
                cells.append((t, col + (len(tok) - len(tok.lstrip()) if sep == "," else 0)))
                col += len(tok) + 1
        r = len(rows)
        values = []
        for c, (ch, column) in enumerate(cells):
            if ch in _FREE:
                values.append(0)
            elif ch in _BLOCKED:
                values.append(1)
            elif ch == "S":
                values.append(0)
                starts.append((r, c, lineno, column))
            elif ch == "T":
                values.append(0)
                goals.append((r, c, lineno, column))
            else:
                raise MapFormatError(
                    source, lineno, column, f"unknown cell character {ch!r} (use 0 . 1 # @ S T)"
                )
        if width is None:
            width = len(values)
        elif len(values) != width:
            raise MapFormatError(
                source, lineno, None, f"row has {len(values)} cells, the first row has {width}"
            )
        rows.append(values)
    if not rows:
        raise MapFormatError(source, None, None, "the map is empty")
    for label, found in (("S (start)", starts), ("T (target)", goals)):
        if len(found) > 1:
            _, _, ln, col = found[1]
            raise MapFormatError(source, ln, col, f"more than one {label} cell")
    start = GridMap.cell_center(*starts[0][:2]) if starts else None
    goal = GridMap.cell_center(*goals[0][:2]) if goals else None
    name = Path(source).stem if source != "<string>" else ""
    return GridMap(np.array(rows, dtype=np.int8), start, goal, cell_size, name)


def check_map_file(path: Path, what: str = "map file") -> None:
    """A map file must be a regular file (not a device such as /dev/zero, a FIFO, which
    would block, or a directory) of at most ``MAX_MAP_FILE_BYTES``; else MapFormatError."""
    import os
    import stat

    from disinfect_env.limits import MAX_MAP_FILE_BYTES

    st = os.stat(path)  # follows a link to its target, which must be a regular file too
    if not stat.S_ISREG(st.st_mode):
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if
                stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a regular file")
        raise MapFormatError(str(path), None, None,
                             f"{what} is {kind}, not a regular file")
    if st.st_size > MAX_MAP_FILE_BYTES:
        raise MapFormatError(str(path), None, None,
                             f"{what} has {st.st_size} bytes, more than the cap of "
                             f"{MAX_MAP_FILE_BYTES} (disinfect_env.limits.MAX_MAP_FILE_BYTES)")


def _read_text(path: Path) -> str:
    check_map_file(path)
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise MapFormatError(
            str(path), None, None, f"not UTF-8 text (byte {e.start}: {e.reason})"
        ) from None
