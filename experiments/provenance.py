"""Whether a row belongs where it is: its own fields recompute its key, and its map is
still the map it was computed on.

* :func:`key_problem`: a row's identity fields (``base_method``, ``method`` (the label),
  ``executor``, ``mission``, ``map_hash``, ``seed``, ``params``, ``tracker``, ``env``) must
  give its ``key`` under :func:`experiments.config_jobs.job_key`; a row copied over another
  job's file with its ``key`` edited to match is caught here, since its method, map or seed
  still say which job it came from.
* :class:`MapCheck`: a row whose map (``map_spec``: a built-in name or a file) now has
  another content hash than the row's ``map_hash`` is *stale*: it was computed on a map that
  has since been edited. The leaderboard leaves such rows out and reports them by path (no
  run replaces them: a rerun writes the edited map's rows under new keys). A map file that
  is gone cannot be checked; its rows are kept (moving a map does not change its key).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from experiments.config_jobs import job_key
from experiments.suite import MAP_LOAD_OPTIONS, MAP_QUERY_KEYS

__all__ = ["KEY_FIELDS", "MapCheck", "key_problem"]

#: the row fields the key is computed from
KEY_FIELDS = ("base_method", "method", "executor", "mission", "map_hash", "seed", "params",
              "tracker", "env")


def key_problem(row: Mapping[str, Any]) -> str | None:
    """Why ``row``'s fields do not give its ``key`` (None if they do)."""
    missing = [f for f in KEY_FIELDS if f not in row]
    if missing:
        return f"missing identity field(s) {', '.join(missing)}"
    try:
        key = job_key(row["base_method"], row["method"], row["map_hash"], row["seed"],
                      row["params"], row["executor"], row["env"], row["tracker"],
                      row["mission"])
    except (TypeError, ValueError) as e:
        return f"its identity fields do not form a key ({e})"
    if key != row.get("key"):
        return (f"its own fields (method {row['method']!r}, executor {row['executor']!r}, "
                f"map {str(row['map_hash'])[:12]}, seed {row['seed']!r}, params, tracker, "
                f"env) give key {key[:16]}..., not its key {str(row.get('key'))[:16]}...: "
                "it is another job's row")
    return None


class MapCheck:
    """The current content hash of each map a row names, computed once per map."""

    def __init__(self) -> None:
        self._hash: dict[str, str | None] = {}
        self._why: dict[str, str] = {}

    def _current(self, spec: Any) -> tuple[str | None, str]:
        from disinfect_env.maps import BUILTIN_NAMES, get_map

        if isinstance(spec, str):
            ident = spec
            if ident not in self._hash:
                if spec in BUILTIN_NAMES:
                    self._hash[ident] = get_map(spec).content_hash()
                else:
                    self._hash[ident] = None  # not a map this version knows: unchecked
        elif isinstance(spec, Mapping) and isinstance(spec.get("path"), str):
            # the file with its load options (a cell size, a downsampling) and its query
            options = {k: spec[k] for k in (*MAP_LOAD_OPTIONS, *MAP_QUERY_KEYS) if k in spec}
            ident = spec["path"] + "".join(f" {k}={v}" for k, v in sorted(options.items()))
            if ident not in self._hash:
                import os

                from experiments.suite import resolve_map

                if not os.path.exists(spec["path"]):
                    self._hash[ident] = None
                else:
                    try:
                        self._hash[ident] = resolve_map(dict(spec)).content_hash()
                    except (OSError, ValueError) as e:
                        self._hash[ident] = ""
                        self._why[ident] = f"it no longer loads ({e})"
        else:
            return None, ""
        return self._hash[ident], ident

    def stale(self, row: Mapping[str, Any]) -> str | None:
        """Why ``row`` is of a map whose content changed since it was written (or None)."""
        now, ident = self._current(row.get("map_spec"))
        if now is None or now == row.get("map_hash"):
            return None
        if now == "":
            return f"its map {ident} changed since the row was written: {self._why[ident]}"
        return (f"its map {ident} changed since the row was written (content hash "
                f"{str(row.get('map_hash'))[:12]} then, {now[:12]} now); left out, and no run "
                "replaces it: a run of the edited map writes rows under new keys")
