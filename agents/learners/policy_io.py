"""The project's saved-policy format, which loads no code, and the guarded loading of
foreign stable-baselines3 ``.zip`` files.

A saved policy is a directory with two files:

* ``policy.json``: the settings, plain JSON: ``format`` (``"disinfect-nav-policy"``),
  ``version`` (1), ``algo`` (``ppo`` or ``dqn``), the SB3 policy class (one of
  :data:`POLICY_CLASSES`, a fixed list: no class is named by the file), its JSON-able
  constructor arguments (``net_arch``, ``log_std_init``, the activation by name, ...), the
  observation and action spaces, the frozen observation normalisation (``obs_norm``), the
  env options the policy expects (``env_kwargs``), the speed shield and stuck recovery, and
  the sha256 of the weights file.
* ``policy.pt``: the network weights, a ``state_dict`` of tensors written by ``torch.save``
  and read with ``torch.load(weights_only=True)``, which unpickles tensors and plain
  containers only: a crafted file cannot run code (Hugging Face's safetensors serves the same
  purpose; it is not a dependency here). Its sha256 is checked against ``policy.json``.

Both are written atomically and never through a symbolic link (:mod:`disinfect_env.files`).

A stable-baselines3 ``.zip`` (``model.save``) holds cloudpickle payloads: loading one runs
whatever code its author put there. :func:`load_policy` loads one only with
``trust_pickle=True`` (``[params.ppo] trust_pickle = true`` in an experiment), and warns
when it does; without it the error says so. :func:`sha256_file` is what the runner's
artifact cache records and checks (``agents.learners.ppo.policy_for_job``).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from disinfect_env.files import write_bytes_atomic, write_text_atomic

__all__ = [
    "FORMAT",
    "POLICY_CLASSES",
    "SETTINGS_FILE",
    "UntrustedPolicyError",
    "VERSION",
    "WEIGHTS_FILE",
    "cached_policy",
    "load_policy",
    "policy_dir",
    "save_policy",
    "sha256_file",
]

FORMAT = "disinfect-nav-policy"
VERSION = 1
SETTINGS_FILE = "policy.json"
WEIGHTS_FILE = "policy.pt"
#: the largest settings file read (a policy's settings are a few kB)
MAX_SETTINGS_BYTES = 16 * 1024 * 1024
#: SB3 policy classes a saved policy may name (for MlpPolicy of PPO and DQN)
POLICY_CLASSES = ("ActorCriticPolicy", "DQNPolicy")
_ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid")
_PLAIN_KWARGS = ("net_arch", "ortho_init", "use_sde", "log_std_init", "full_std",
                 "use_expln", "squash_output", "share_features_extractor", "normalize_images")


class UntrustedPolicyError(ValueError):
    """A foreign pickle-based policy file and no ``trust_pickle=True``."""


def _policy_class(name: str) -> type:
    if name == "ActorCriticPolicy":
        from stable_baselines3.common.policies import ActorCriticPolicy

        return ActorCriticPolicy
    if name == "DQNPolicy":
        from stable_baselines3.dqn.policies import DQNPolicy

        return DQNPolicy
    raise ValueError(f"unsupported policy class {name!r} (supported: {', '.join(POLICY_CLASSES)})")


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def policy_dir(path: str | os.PathLike) -> Path:
    """The directory a policy is saved in: ``path`` itself, or the folder of a file path
    (``.../ppo.zip`` or ``.../policy.json``, the names earlier versions and callers use)."""
    p = Path(path)
    if p.suffix.lower() in (".zip", ".json", ".pt"):
        return p.parent
    return p


# ----------------------------------------------------------------------------- spaces
def _space_to_json(space: Any) -> dict[str, Any]:
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        return {"type": "Box", "low": space.low.tolist(), "high": space.high.tolist(),
                "shape": list(space.shape), "dtype": str(space.dtype)}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    raise ValueError(f"the policy format stores Box and Discrete spaces, not "
                     f"{type(space).__name__}")


def _space_from_json(d: Any, where: str) -> Any:
    from gymnasium import spaces

    if not isinstance(d, dict) or d.get("type") not in ("Box", "Discrete"):
        raise ValueError(f"{where}: expected a Box or Discrete space, got {d!r:.80}")
    if d["type"] == "Discrete":
        return spaces.Discrete(int(d["n"]), start=int(d.get("start", 0)))
    dtype = np.dtype(d["dtype"])
    if dtype.kind != "f":
        raise ValueError(f"{where}: a Box space of floats expected, got {dtype}")
    shape = tuple(int(n) for n in d["shape"])
    low = np.asarray(d["low"], dtype=dtype).reshape(shape)
    high = np.asarray(d["high"], dtype=dtype).reshape(shape)
    return spaces.Box(low, high, shape, dtype)


# ----------------------------------------------------------------------------- save
def _constructor_kwargs(sb3_policy: Any) -> dict[str, Any]:
    """The JSON-able constructor arguments of an SB3 policy; what the format cannot store
    (a custom feature extractor, an unknown activation) is a ValueError."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    params = sb3_policy._get_constructor_parameters()
    fe = params.get("features_extractor_class", FlattenExtractor)
    if fe is not FlattenExtractor or params.get("features_extractor_kwargs"):
        raise ValueError("the policy format stores MlpPolicy networks (FlattenExtractor) only")
    kwargs = {k: params[k] for k in _PLAIN_KWARGS if k in params}
    if isinstance(kwargs.get("net_arch"), dict):
        kwargs["net_arch"] = {k: list(v) for k, v in kwargs["net_arch"].items()}
    elif kwargs.get("net_arch") is not None:
        kwargs["net_arch"] = list(kwargs["net_arch"])
    act = params.get("activation_fn")
    if act is not None:
        if act.__name__ not in _ACTIVATIONS:
            raise ValueError(f"the policy format does not know the activation {act.__name__}")
        kwargs["activation_fn"] = act.__name__
    return kwargs


def save_policy(policy: Any, path: str | os.PathLike) -> Path:
    """Save a :class:`agents.learners.ppo.NormalizedPolicy` in the policy format (module
    doc) under :func:`policy_dir` of ``path``; returns that directory."""
    import torch

    d = policy_dir(path)
    d.mkdir(parents=True, exist_ok=True)
    model = policy.model
    sb3_policy = getattr(model, "policy", model)  # an SB3 algorithm or its policy
    cls_name = type(sb3_policy).__name__
    if cls_name not in POLICY_CLASSES:
        raise ValueError(f"cannot save a {cls_name} in the policy format "
                         f"(supported: {', '.join(POLICY_CLASSES)})")
    buf = io.BytesIO()
    torch.save({k: v.detach().cpu() for k, v in sb3_policy.state_dict().items()}, buf)
    weights = buf.getvalue()
    norm = None if policy.obs_mean is None else {
        "mean": policy.obs_mean.tolist(), "var": policy.obs_var.tolist(),
        "clip_obs": policy.clip_obs, "epsilon": policy.epsilon}
    settings = {
        "format": FORMAT,
        "version": VERSION,
        "algo": "dqn" if cls_name == "DQNPolicy" else "ppo",
        "policy_class": cls_name,
        "policy_kwargs": _constructor_kwargs(sb3_policy),
        "observation_space": _space_to_json(sb3_policy.observation_space),
        "action_space": _space_to_json(sb3_policy.action_space),
        "obs_norm": norm,
        "env_kwargs": policy.env_kwargs,
        "shield": None if policy.shield is None else policy.shield.to_json(),
        "recovery": None if policy.recovery is None else policy.recovery.to_json(),
        "weights_sha256": hashlib.sha256(weights).hexdigest(),
    }
    write_bytes_atomic(d / WEIGHTS_FILE, weights)
    write_text_atomic(d / SETTINGS_FILE, json.dumps(settings, indent=1) + "\n")
    return d


# ----------------------------------------------------------------------------- load
def _read_settings(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"no saved policy settings at {path}")
    if path.stat().st_size > MAX_SETTINGS_BYTES:
        raise ValueError(f"{path}: larger than {MAX_SETTINGS_BYTES} bytes, not a policy file")
    try:
        s = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise ValueError(f"{path}: not a policy settings file ({e})") from None
    if not isinstance(s, dict) or s.get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} settings file")
    if s.get("version") != VERSION:
        raise ValueError(f"{path}: policy format version {s.get('version')!r}, this version "
                         f"reads {VERSION}")
    return s


def _load_native(d: Path, policy_cls: Any) -> Any:
    import torch

    s = _read_settings(d / SETTINGS_FILE)
    wpath = d / WEIGHTS_FILE
    if not wpath.is_file():
        raise FileNotFoundError(f"no policy weights at {wpath}")
    data = wpath.read_bytes()
    if hashlib.sha256(data).hexdigest() != s.get("weights_sha256"):
        raise ValueError(f"{wpath}: its sha256 does not match the one in {SETTINGS_FILE} "
                         "(a damaged or replaced file)")
    try:
        state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any unpickling refusal is a bad file
        raise ValueError(f"{wpath}: not a weights file ({type(e).__name__}: {e})") from None
    cls = _policy_class(str(s.get("policy_class")))
    kwargs = dict(s.get("policy_kwargs") or {})
    if "activation_fn" in kwargs:
        name = kwargs["activation_fn"]
        if name not in _ACTIVATIONS:
            raise ValueError(f"{d / SETTINGS_FILE}: unknown activation {name!r}")
        kwargs["activation_fn"] = getattr(torch.nn, name)
    unknown = [k for k in kwargs if k not in (*_PLAIN_KWARGS, "activation_fn")]
    if unknown:
        raise ValueError(f"{d / SETTINGS_FILE}: unknown policy argument(s) {unknown}")
    obs_space = _space_from_json(s.get("observation_space"), "observation_space")
    act_space = _space_from_json(s.get("action_space"), "action_space")
    net = cls(obs_space, act_space, lambda _: 0.0, **kwargs)
    try:
        net.load_state_dict(state, strict=True)
    except (RuntimeError, TypeError, AttributeError) as e:
        raise ValueError(f"{wpath}: the weights do not fit the network of "
                         f"{SETTINGS_FILE} ({e})") from None
    net.set_training_mode(False)
    shield = recovery = None
    if s.get("shield") is not None:
        from agents.learners.shield import SpeedShield, StuckRecovery

        shield = SpeedShield.from_json(s["shield"])
        if s.get("recovery") is not None:
            recovery = StuckRecovery.from_json(shield, s["recovery"])
    norm = s.get("obs_norm")
    env_kwargs = s.get("env_kwargs") or {}
    if norm is None:
        return policy_cls(net, env_kwargs=env_kwargs, shield=shield, recovery=recovery)
    return policy_cls(net, norm["mean"], norm["var"], norm["clip_obs"], norm["epsilon"],
                      env_kwargs=env_kwargs, shield=shield, recovery=recovery)


def _load_sb3_zip(zpath: Path, algo: str, policy_cls: Any) -> Any:
    """The first versions' files: an SB3 zip (pickles) with JSON side files."""
    if algo == "ppo":
        from stable_baselines3 import PPO as cls
    else:
        from stable_baselines3 import DQN as cls
    model = cls.load(str(zpath), device="cpu")
    d = zpath.parent

    def side(name: str) -> Any:
        p = d / name
        return json.loads(p.read_text()) if p.is_file() else None

    norm, kw = side("obs_norm.json"), side("env_kwargs.json") or {}
    shield = recovery = None
    if side("shield.json") is not None:
        from agents.learners.shield import SpeedShield, StuckRecovery

        shield = SpeedShield.from_json(side("shield.json"))
        if side("recovery.json") is not None:
            recovery = StuckRecovery.from_json(shield, side("recovery.json"))
    if norm is None:
        return policy_cls(model, env_kwargs=kw, shield=shield, recovery=recovery)
    return policy_cls(model, norm["mean"], norm["var"], norm["clip_obs"], norm["epsilon"],
                      env_kwargs=kw, shield=shield, recovery=recovery)


def load_policy(path: str | os.PathLike, algo: str = "ppo", *, trust_pickle: bool = False,
                policy_cls: Any) -> Any:
    """Load a saved policy: a directory in the policy format (or a file path inside it,
    such as the ``.../ppo.zip`` name a checkpoint was given; the policy format wins when a
    directory holds both), or, with
    ``trust_pickle=True`` only, a foreign stable-baselines3 ``.zip`` (a warning says that
    it may run code). Returns ``policy_cls(model, obs_mean, obs_var, clip_obs, epsilon,
    env_kwargs=, shield=, recovery=)``: :class:`agents.learners.ppo.NormalizedPolicy`, which
    :func:`agents.learners.ppo.load_ppo` passes (this module imports no learner)."""
    if not isinstance(trust_pickle, bool):
        raise TypeError(f"trust_pickle must be True or False, got {trust_pickle!r}")
    p = Path(path)
    zpath = None
    if (policy_dir(p) / SETTINGS_FILE).exists():  # the policy format first, always
        return _load_native(policy_dir(p), policy_cls)
    if p.suffix.lower() == ".zip" and p.is_file():
        zpath = p
    elif p.is_dir() and (p / f"{algo}.zip").is_file():
        zpath = p / f"{algo}.zip"
    if zpath is None:
        raise FileNotFoundError(f"no saved policy at {p} (expected a directory with "
                                f"{SETTINGS_FILE} and {WEIGHTS_FILE})")
    if not trust_pickle:
        raise UntrustedPolicyError(
            f"{zpath} is a stable-baselines3 zip: it holds pickles, and loading it runs any "
            "code its author put in it. Load it only if you trust its source, with "
            "trust_pickle=True ([params.ppo] trust_pickle = true); or re-save a trusted "
            "policy in the policy format (policy.json + policy.pt), which loads no code"
        )
    warnings.warn(f"loading {zpath}, a pickle-based stable-baselines3 zip "
                  "(trust_pickle=True): it can run code", stacklevel=2)
    return _load_sb3_zip(zpath, algo, policy_cls)


# ----------------------------------------------------------------------------- cache
#: the files of a cached policy whose sha256 ``done.json`` records
CACHED_FILES = (SETTINGS_FILE, WEIGHTS_FILE, "curve.json")


def cached_policy(artifacts_dir: str | os.PathLike, key: str, train: Any,
                  policy_cls: Any) -> tuple[Any, dict]:
    """The runner's artifact cache of a trained policy: ``artifacts_dir/ppo-<key>/`` in the
    policy format plus ``curve.json`` and ``done.json``, which records the sha256 of each
    of them when they were written. Behind a file lock, so parallel jobs train once.

    A cached policy loads only if every file still has its recorded hash (else a ValueError
    naming the file); a ``done.json`` without hashes (an earlier version's cache, whose
    ``ppo.zip`` holds pickles) is not loaded: the policy is trained again.
    ``train(directory)`` trains and saves there, returning (policy, curve). Returns
    (policy, {"train_time_s", "learning_curve", "env_kwargs"}).
    """
    import fcntl
    import time

    from disinfect_env.files import SymlinkError, open_nofollow

    root = Path(artifacts_dir)
    root.mkdir(parents=True, exist_ok=True)
    d = root / f"ppo-{key}"
    if d.is_symlink():
        raise SymlinkError(d)
    fd = open_nofollow(root / f"ppo-{key}.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        done = d / "done.json"
        if done.is_file() and not done.is_symlink():
            try:
                rec = json.loads(done.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                rec = None
            files = rec.get("files") if isinstance(rec, dict) else None
            if isinstance(files, dict) and sorted(files) == sorted(CACHED_FILES):
                for name in CACHED_FILES:
                    p = d / name
                    if p.is_symlink() or not p.is_file() or sha256_file(p) != files[name]:
                        raise ValueError(
                            f"cached policy file {p} does not match the sha256 recorded in "
                            f"{done} when it was written (damaged or replaced); delete {d} "
                            "to train it again")
                pol = _load_native(d, policy_cls)
                curve = json.loads((d / "curve.json").read_text(encoding="utf-8"))
                return pol, {"train_time_s": 0.0, "learning_curve": curve,
                             "env_kwargs": dict(pol.env_kwargs)}
            warnings.warn(f"{d} has no recorded hashes (an earlier version's cache, or "
                          "damaged): not loaded, the policy is trained again", stacklevel=2)
        t0 = time.perf_counter()
        pol, curve = train(str(d))
        train_s = time.perf_counter() - t0
        hashes = {name: sha256_file(d / name) for name in CACHED_FILES}
        write_text_atomic(done, json.dumps({"train_time_s": train_s, "key": key,
                                            "format": FORMAT, "files": hashes}) + "\n")
        return pol, {"train_time_s": train_s, "learning_curve": curve,
                     "env_kwargs": dict(pol.env_kwargs)}
    finally:
        os.close(fd)  # releases the lock
