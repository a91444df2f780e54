"""Typed configuration of a residual-PPO run, loaded from layered YAML.

A config file (``agents/configs/ppo_residual.yaml``, :data:`DEFAULT_CONFIG`) has these layers, applied in this order::

    defaults:            # env / ppo / train / eval sections, shared by every run
      env: {...}
      ppo: {...}
      train: {...}
      eval: {...}
    gaits:               # per-gait overrides, keyed by gait name (cpg_env/configs/gaits.yaml)
      trot: {env: {...}, ppo: {...}}
    direct:              # overrides for PPO from scratch (env.action_mode == "direct")
      ppo: {...}
    robust:              # overrides for robust residuals (train.variant == "robust")
      env: {...}

then the caller's ``overrides`` (the command line) on top of everything. A resolved
``config.yaml`` from a run folder (plain ``env`` / ``ppo`` / ``train`` / ``eval`` sections) is accepted too,
so ``--config runs/<run>/config.yaml`` reproduces that run.

Unknown keys at any level raise :class:`ConfigError` naming the key, where it was and the valid
keys; values of the wrong type raise it naming the field and the expected type.

The dataclasses themselves live in :mod:`agents.config_schema`, the key and type checks in
:mod:`agents.config_checks`; every name they offer users is importable from here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path
from typing import Any

import yaml

from agents.config_checks import ConfigError, _check_keys, _mapping, _merge
from agents.config_schema import Config, EnvConfig, EvalConfig, PPOConfig, TrainConfig
from cpg_env.core.gaits import gait_names, resolve_gait
from cpg_env.core.mapping import load_mapping_table
from cpg_env.core.yaml_loader import YAMLFileError, parse_yaml

CONFIG_DIR = Path(str(files("agents") / "configs"))
"""The shipped training configs (``agents/configs/``, package data: a wheel installs them)."""
DEFAULT_CONFIG = CONFIG_DIR / "ppo_residual.yaml"
"""The default training config: per-gait, multi-gait and from-scratch layers (``python -m agents.train``'s
``--config`` unless given)."""

SECTIONS: tuple[str, ...] = ("env", "ppo", "train", "eval")
LAYERS: tuple[str, ...] = ("defaults", "gaits", "multi_gait", "direct", "robust")


# --- YAML -------------------------------------------------------------------------------------


def read_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML file's top-level mapping (an empty file is an empty mapping), read by the project's
    one loader (:mod:`cpg_env.core.yaml_loader`: ``3e-4`` and ``1.5e4`` are floats, a duplicate key is
    an error)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} not found")
    try:
        data = parse_yaml(path.read_text(), path, "config file")
    except YAMLFileError as error:
        raise ConfigError(str(error)) from error
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping, got {type(data).__name__}")
    return data


def to_yaml(config: Config, path: str | Path | None = None) -> str:
    """The resolved config as YAML (written to ``path`` if given); ``load_config`` reads it back."""
    text = "# Resolved CPGQuad residual-PPO config (agents/config.py); every field is spelled out.\n"
    text += yaml.safe_dump(config.to_dict(), sort_keys=False, default_flow_style=False)
    if path is not None:
        Path(path).write_text(text)
    return text


def load_config(path: str | Path) -> Config:
    """Read a resolved config (``env`` / ``ppo`` / ``train`` / ``eval`` sections), e.g. a run's config.yaml
    (one written before a section existed takes that section's defaults)."""
    data = read_yaml(path)
    _check_keys(data, Config, str(path))
    return Config.from_dict(data, where=str(path))


def resolve_config(
    path: str | Path,
    gait: str | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Config:
    """Resolve a layered config file for ``gait`` (None: the file's default gait).

    Layers: ``defaults``, then ``gaits[gait]`` for a single-gait run or ``multi_gait`` for a run
    whose gaits share one policy, then ``direct`` if the resulting ``env.action_mode`` is
    ``"direct"``, then ``robust`` if ``train.variant`` is ``"robust"``, then ``overrides`` (nested ``{"train": {"seed": 1}, ...}``), which always win.
    """
    where = str(path)
    data = read_yaml(path)
    overrides = dict(overrides or {})
    _check_keys(overrides, Config, "overrides")
    if set(data) <= set(SECTIONS):
        layered: dict[str, Any] = {"defaults": data}  # a resolved config.yaml
    else:
        unknown = sorted(set(data) - set(LAYERS))
        if unknown:
            raise ConfigError(
                f"{where}: unknown top-level key {unknown[0]!r}; valid keys are {list(LAYERS)} "
                f"(or only {list(SECTIONS)} for a resolved config)"
            )
        layered = data

    defaults = _mapping(layered.get("defaults"), f"{where}: defaults")
    _check_keys(defaults, Config, f"{where}: defaults")
    per_gait = _mapping(layered.get("gaits"), f"{where}: gaits")
    known = gait_names()
    for name, layer in per_gait.items():
        if name not in known:
            raise ConfigError(f"{where}: gaits: unknown gait {name!r}; valid gaits are {list(known)}")
        _check_keys(_mapping(layer, f"{where}: gaits.{name}"), Config, f"{where}: gaits.{name}")
    direct = _mapping(layered.get("direct"), f"{where}: direct")
    _check_keys(direct, Config, f"{where}: direct")
    multi = _mapping(layered.get("multi_gait"), f"{where}: multi_gait")
    _check_keys(multi, Config, f"{where}: multi_gait")
    robust = _mapping(layered.get("robust"), f"{where}: robust")
    _check_keys(robust, Config, f"{where}: robust")

    layers = [defaults]
    if gait is not None:
        layers.append({"env": {"gait": gait}})
    peek = _merge(*layers, overrides)
    env_peek = peek.get("env", {})
    if env_peek.get("multi_gait"):
        layers.append(multi)
    else:
        chosen = env_peek.get("gait", EnvConfig.gait)
        layers.append(per_gait.get(chosen) or {})
    if _merge(*layers, overrides).get("env", {}).get("action_mode") == "direct":
        layers.append(direct)
    if _merge(*layers, overrides).get("train", {}).get("variant") == "robust":
        layers.append(robust)
    return Config.from_dict(_merge(*layers, overrides), where=where)


def pin_gait_settings(config: Config) -> Config:
    """A single-gait residual config with the gait's tuned mapping and frequency written in.

    A policy is trained on one mapping; pinning it in the run's config.yaml keeps a later
    re-tuning of cpg_env/configs/mapping.yaml from changing the gait under the policy. Multi-gait and
    direct configs come back as they are (the first use each gait's own set, the second none).
    """
    env = config.env
    if env.multi_gait or env.action_mode != "residual":
        return config
    mapping, frequency = load_mapping_table().settings_for(
        resolve_gait(env.gait), env.mapping, env.frequency_hz
    )
    pinned = dataclasses.replace(env, mapping=mapping, frequency_hz=frequency)
    return dataclasses.replace(config, env=pinned)


def with_overrides(config: Config, overrides: Mapping[str, Any]) -> Config:
    """A copy of ``config`` with nested ``overrides`` applied (validated like a file)."""
    _check_keys(overrides, Config, "overrides")
    return Config.from_dict(_merge(config.to_dict(), overrides))


__all__ = [
    "CONFIG_DIR",
    "DEFAULT_CONFIG",
    "Config",
    "ConfigError",
    "EnvConfig",
    "EvalConfig",
    "PPOConfig",
    "TrainConfig",
    "load_config",
    "pin_gait_settings",
    "read_yaml",
    "resolve_config",
    "to_yaml",
    "with_overrides",
]
