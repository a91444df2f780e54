"""Typed configuration of a residual-PPO run, loaded from layered YAML.

A config file (``agents/configs/ppo_residual.yaml``, :data:`DEFAULT_CONFIG`) has three layers, applied in this order::

    defaults:            # env / ppo / train sections, shared by every run
      env: {...}
      ppo: {...}
      train: {...}
    gaits:               # per-gait overrides, keyed by gait name (cpg_env/configs/gaits.yaml)
      trot: {env: {...}, ppo: {...}}
    direct:              # overrides for PPO from scratch (env.action_mode == "direct")
      ppo: {...}

then the caller's ``overrides`` (the command line) on top of everything. A resolved
``config.yaml`` from a run folder (plain ``env`` / ``ppo`` / ``train`` sections) is accepted too,
so ``--config runs/<run>/config.yaml`` reproduces that run.

Unknown keys at any level raise :class:`ConfigError` naming the key, where it was and the valid
keys; values of the wrong type raise it naming the field and the expected type.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from cpg_env import registered_ids
from cpg_env.core.checks import is_real_number
from cpg_env.core.env_config import CPGQuadConfig
from cpg_env.core.gaits import gait_names, resolve_gait
from cpg_env.core.mapping import load_mapping_table
from cpg_env.core.yaml_loader import YAMLFileError, parse_yaml

CONFIG_DIR = Path(str(files("agents") / "configs"))
"""The shipped training configs (``agents/configs/``, package data: a wheel installs them)."""
DEFAULT_CONFIG = CONFIG_DIR / "ppo_residual.yaml"
"""The default training config: per-gait, multi-gait and from-scratch layers (``python -m agents.train``'s
``--config`` unless given)."""

SECTIONS: tuple[str, ...] = ("env", "ppo", "train")
LAYERS: tuple[str, ...] = ("defaults", "gaits", "multi_gait", "direct")


class ConfigError(ValueError):
    """A config file or override that does not fit the dataclasses below."""


@dataclass(frozen=True)
class EnvConfig(CPGQuadConfig):
    """The environment: the env's own settings (:class:`cpg_env.core.env_config.CPGQuadConfig`, every
    field and default inherited from there) plus the vectorisation around it."""

    gait: str = "trot"
    """Gait name from cpg_env/configs/gaits.yaml (a run's gait is a name, so that its config.yaml says
    which; the gait of every episode unless ``multi_gait`` is set)."""
    env_id: str = "CPGQuad-v0"
    """Gymnasium id of the environment: one registered for :class:`cpg_env.core.env.CPGQuadEnv`
    (:func:`cpg_env.registered_ids`), since the settings above are that env's."""
    multi_gait: tuple[str, ...] = ()
    """If not empty, each episode's gait is drawn uniformly from these names at reset."""
    n_envs: int = 4
    """Environments stepped per policy call."""
    vec_env: Literal["auto", "dummy", "subproc", "native"] = "dummy"
    """``dummy``: all envs in this process; ``subproc``: one process each; ``auto``: subproc if n_envs > 1;
    ``native``: every robot in one :class:`cpg_env.core.vector_env.CPGQuadVectorEnv` (one MuJoCo call a step,
    on every CPU; the same numbers as ``dummy`` for the same seeds).

    One env step takes ~0.3 ms, less than a SubprocVecEnv round trip, so on few cores ``dummy``
    is faster (2 cores: 1,400 vs 710 env steps/s with 2 envs). The choice is one of speed only:
    both hand the policy float32 rewards (agents.residual_ppo.Float32RewardSubprocVecEnv), so the
    same seed trains the same weights, bit for bit, with either (tested)."""
    norm_obs: bool = True
    """Normalise observations with running statistics (VecNormalize)."""
    norm_reward: bool = True
    """Scale rewards by the running std of the discounted return (VecNormalize)."""
    clip_obs: float = 10.0
    """Clip normalised observations to +-clip_obs."""

    def __post_init__(self) -> None:
        own = [f for f in dataclasses.fields(self) if f.name == "gait" or f.name not in _ENV_SETTINGS]
        _check_types(self, own, "env")  # the env's own settings are checked by CPGQuadConfig
        known = gait_names()
        for name in (self.gait, *self.multi_gait):
            if name not in known:
                raise ConfigError(f"env: unknown gait {name!r}; valid gaits are {list(known)}")
        try:
            super().__post_init__()
        except ValueError as error:
            raise ConfigError(f"env: {error}") from error
        valid_ids = registered_ids()
        if self.env_id not in valid_ids:
            raise ConfigError(
                f"env.env_id {self.env_id!r} is not a registered CPGQuad id; valid ids are {list(valid_ids)}"
            )
        _check("env.n_envs", self.n_envs >= 1, "must be >= 1", self.n_envs)
        _check("env.clip_obs", self.clip_obs > 0, "must be > 0", self.clip_obs)

    def settings(self) -> CPGQuadConfig:
        """The env's own settings, without the vectorisation."""
        return CPGQuadConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(CPGQuadConfig)})

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``gym.make(env_id, **kwargs)``: the env's settings."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(CPGQuadConfig)}


@dataclass(frozen=True)
class PPOConfig:
    """Stable-Baselines3 PPO hyperparameters and the policy network."""

    learning_rate: float = 3e-4
    """Adam step size."""
    anneal_lr: bool = False
    """Decay the learning rate linearly to 0 over the run."""
    n_steps: int = 512
    """Steps per environment per rollout."""
    batch_size: int = 256
    """Minibatch size of each gradient step."""
    n_epochs: int = 10
    """Passes over each rollout."""
    gamma: float = 0.99
    """Discount factor (also VecNormalize's reward discount)."""
    gae_lambda: float = 0.95
    """GAE bias/variance trade-off."""
    clip_range: float = 0.2
    """PPO probability-ratio clip."""
    ent_coef: float = 0.0
    """Entropy bonus weight."""
    vf_coef: float = 0.5
    """Value loss weight."""
    max_grad_norm: float = 0.5
    """Gradient norm clip."""
    target_kl: float | None = None
    """Stop an update's epochs early past this KL; None never stops."""
    log_std_init: float = -1.6
    """Initial log std of the Gaussian policy (small: the residual starts near the hand-tuned gait)."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of the policy and the value networks (separate, same shape)."""
    activation: Literal["tanh", "relu", "elu"] = "tanh"
    """Hidden activation."""
    ortho_init: bool = True
    """SB3's orthogonal initialisation (gain 0.01 on the action head)."""
    zero_init_action_mean: bool = True
    """Zero the action head's weights and bias so the initial mean action is exactly 0."""
    device: str = "cpu"
    """Torch device; small MLPs run fastest on the CPU."""

    def __post_init__(self) -> None:
        _check_types(self, dataclasses.fields(self), "ppo")
        _check("ppo.learning_rate", self.learning_rate > 0, "must be > 0", self.learning_rate)
        _check("ppo.n_steps", self.n_steps >= 2, "must be >= 2", self.n_steps)
        _check("ppo.batch_size", self.batch_size >= 2, "must be >= 2", self.batch_size)
        _check("ppo.n_epochs", self.n_epochs >= 1, "must be >= 1", self.n_epochs)
        _check("ppo.gamma", 0 < self.gamma <= 1, "must be in (0, 1]", self.gamma)
        _check("ppo.gae_lambda", 0 <= self.gae_lambda <= 1, "must be in [0, 1]", self.gae_lambda)
        _check("ppo.clip_range", self.clip_range > 0, "must be > 0", self.clip_range)
        _check("ppo.vf_coef", self.vf_coef >= 0, "must be >= 0", self.vf_coef)
        _check("ppo.max_grad_norm", self.max_grad_norm > 0, "must be > 0", self.max_grad_norm)
        if self.target_kl is not None:
            _check("ppo.target_kl", self.target_kl > 0, "must be > 0 or null", self.target_kl)
        _check("ppo.net_arch", all(n >= 1 for n in self.net_arch), "sizes must be >= 1", self.net_arch)


@dataclass(frozen=True)
class TrainConfig:
    """Budget, seeding, checkpoints and logging of one run."""

    exp_name: str = "ppo_residual"
    """Experiment name, the second part of the run folder name."""
    total_timesteps: int = 500_000
    """Environment steps of the whole run (a resumed run trains up to this count)."""
    seed: int = 0
    """Seed of the policy and of env i (seed + i)."""
    checkpoint_every_steps: int = 100_000
    """Write a checkpoint (a ``checkpoints/step_<n>/`` folder) every this many environment steps."""
    log_every_steps: int = 20_000
    """Print env steps per second and episode statistics every this many steps."""
    run_root: str = "runs"
    """Folder that holds the run folders."""
    progress_bar: bool = True
    """Show a tqdm progress bar."""
    tensorboard: bool = True
    """Write TensorBoard logs into the run folder."""
    stats_window_episodes: int = 20
    """Episodes averaged for the logged episode reward and speed."""
    torch_threads: int = 1
    """Torch CPU threads: 1 leaves the other cores to the environments."""

    def __post_init__(self) -> None:
        _check_types(self, dataclasses.fields(self), "train")
        _check("train.total_timesteps", self.total_timesteps >= 1, "must be >= 1", self.total_timesteps)
        _check("train.seed", 0 <= self.seed < 2**32, "must be in [0, 2**32) (numpy's seeds)", self.seed)
        _check(
            "train.checkpoint_every_steps",
            self.checkpoint_every_steps >= 1,
            "must be >= 1",
            self.checkpoint_every_steps,
        )
        _check("train.log_every_steps", self.log_every_steps >= 1, "must be >= 1", self.log_every_steps)
        _check(
            "train.stats_window_episodes",
            self.stats_window_episodes >= 1,
            "must be >= 1",
            self.stats_window_episodes,
        )
        _check("train.torch_threads", self.torch_threads >= 1, "must be >= 1", self.torch_threads)
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", self.exp_name):
            raise ConfigError(
                f"train.exp_name must be letters, digits, '_', '-' or '.', got {self.exp_name!r}"
            )


@dataclass(frozen=True)
class Config:
    """A resolved run configuration."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """The environment."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """The algorithm."""
    train: TrainConfig = field(default_factory=TrainConfig)
    """The run."""

    def __post_init__(self) -> None:
        last_seed = self.train.seed + self.env.n_envs - 1  # env i is seeded with seed + i
        _check(
            "train.seed",
            last_seed < 2**32,
            f"+ env.n_envs - 1 = {last_seed} must be < 2**32",
            self.train.seed,
        )
        rollout = self.ppo.n_steps * self.env.n_envs
        if self.ppo.batch_size > rollout:
            raise ConfigError(
                f"ppo.batch_size={self.ppo.batch_size} is larger than a rollout "
                f"(ppo.n_steps * env.n_envs = {self.ppo.n_steps} * {self.env.n_envs} = {rollout})"
            )

    @property
    def gait_label(self) -> str:
        """The gait part of the run name: the gait, or ``multi-<gaits>`` for multi-gait runs."""
        return "multi-" + "-".join(self.env.multi_gait) if self.env.multi_gait else self.env.gait

    def run_name(self, timestamp: str) -> str:
        """``<env>__<exp>_<gait>__<seed>__<timestamp>``, CleanRL style."""
        return f"{self.env.env_id}__{self.train.exp_name}_{self.gait_label}__{self.train.seed}__{timestamp}"

    def to_dict(self) -> dict[str, Any]:
        """Plain dicts, lists and scalars (tuples become lists), ready for YAML."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "config") -> Config:
        """Build and validate a config from nested dicts (missing fields take their defaults)."""
        return _build(cls, data, where)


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
    """Read a resolved config (``env`` / ``ppo`` / ``train`` sections), e.g. a run's config.yaml."""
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
    ``"direct"``, then ``overrides`` (nested ``{"train": {"seed": 1}, ...}``), which always win.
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


# --- validation -------------------------------------------------------------------------------


def _check(name: str, ok: bool, what: str, value: object) -> None:
    if not ok:
        raise ConfigError(f"{name} {what}, got {value!r}")


_ENV_SETTINGS = frozenset(f.name for f in dataclasses.fields(CPGQuadConfig))


def _check_types(config: Any, fields: Sequence[dataclasses.Field], section: str) -> None:
    """Each of ``fields`` of the frozen ``config`` checked against its type hint as a config file's
    value is (:func:`_coerce`), so ``PPOConfig(n_steps="512")`` is refused as the YAML would be."""
    hints = _hints(type(config))
    for f in fields:
        value = _coerce(getattr(config, f.name), hints[f.name], f"{section}.{f.name}")
        object.__setattr__(config, f.name, value)  # an int given for a float becomes that float


def _mapping(value: object, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {type(value).__name__} {value!r}")
    return dict(value)


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _check_keys(data: Mapping[str, Any], cls: type, where: str) -> None:
    """Raise on any key, at any depth, that is not a field of ``cls`` (or of its nested dataclasses)."""
    data = _mapping(data, where)
    hints = _hints(cls)
    valid = [f.name for f in dataclasses.fields(cls)]
    for key, value in data.items():
        if key not in valid:
            raise ConfigError(f"{where}: unknown key {key!r}; valid keys are {valid}")
        hint = hints[key]
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            _check_keys(value, hint, f"{where}.{key}")


def _build(cls: type, data: Mapping[str, Any], where: str) -> Any:
    data = _mapping(data, where)
    _check_keys(data, cls, where)
    hints = _hints(cls)
    kwargs = {key: _coerce(value, hints[key], f"{where}.{key}") for key, value in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as error:  # the dataclasses' own checks, the env's too: say where
        raise ConfigError(f"{where}: {error}") from error


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def _coerce(value: Any, hint: Any, where: str) -> Any:
    """``value`` checked against the type hint ``hint`` (ints are accepted as floats)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping of {list(_hints(hint))}, got {value!r}")
        return _build(hint, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            if type(None) in args:
                return None
            raise ConfigError(f"{where}: expected {_type_name(hint)}, got null")
        others = [a for a in args if a is not type(None)]
        errors = []
        for option in others:
            try:
                return _coerce(value, option, where)
            except ConfigError as error:
                errors.append(str(error))
        raise ConfigError(
            errors[0] if len(errors) == 1 else f"{where}: expected {_type_name(hint)}, got {value!r}"
        )
    if origin is Literal:
        if value not in args:
            raise ConfigError(f"{where}: must be one of {list(args)}, got {value!r}")
        return value
    if origin in (tuple, list):
        if isinstance(value, str) or not isinstance(value, Sequence):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        item = args[0] if args else Any
        items = [_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if hint is Any:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {type(value).__name__} {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ConfigError(f"{where}: expected an integer, got {type(value).__name__} {value!r}")
        return int(value)
    if hint is float:
        if not is_real_number(value):
            raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {type(value).__name__} {value!r}")
        return value
    raise TypeError(f"{where}: no config coercion for type {hint!r}")  # a bug in the dataclasses


def _merge(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge mappings left to right; later non-mapping values replace earlier ones."""
    out: dict[str, Any] = {}
    for layer in layers:
        for key, value in layer.items():
            if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
                out[key] = _merge(out[key], value)
            elif isinstance(value, Mapping):
                out[key] = _merge(value)
            else:
                out[key] = value
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


__all__ = [
    "CONFIG_DIR",
    "DEFAULT_CONFIG",
    "Config",
    "ConfigError",
    "EnvConfig",
    "PPOConfig",
    "TrainConfig",
    "load_config",
    "pin_gait_settings",
    "read_yaml",
    "resolve_config",
    "to_yaml",
    "with_overrides",
]
