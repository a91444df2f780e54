"""Gymnasium's vector-env conventions that :class:`cpg_env.core.vector_env.CPGQuadVectorEnv` keeps:
infos batched with ``_key`` masks (as :class:`gymnasium.vector.SyncVectorEnv` batches them),
per-env seeds, reset masks, the autoreset mode and thread count, and which envs one batched step
can run (wrappers that change only ``reset``, one step shape and model)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

AUTORESET_MODES: tuple[str, ...] = tuple(mode.value for mode in AutoresetMode)


def default_num_threads(num_envs: int) -> int:
    """Threads for ``num_envs`` robots: every CPU this process may run on, at most one per robot."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, min(num_envs, cpus))


def check_vector_settings(
    autoreset_mode: AutoresetMode | str, max_episode_steps: int | None, num_threads: int | None, num_envs: int
) -> tuple[AutoresetMode, int]:
    """The autoreset mode and thread count, checked (None threads: :func:`default_num_threads`)."""
    try:
        mode = AutoresetMode(autoreset_mode)
    except ValueError:
        raise ValueError(f"autoreset_mode must be one of {AUTORESET_MODES}, got {autoreset_mode!r}") from None
    if max_episode_steps is not None and not (
        isinstance(max_episode_steps, int | np.integer) and max_episode_steps >= 1
    ):
        raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}")
    num_threads = default_num_threads(num_envs) if num_threads is None else num_threads
    if not (isinstance(num_threads, int) and num_threads >= 1):
        raise ValueError(f"num_threads must be an integer >= 1, got {num_threads!r}")
    return mode, num_threads


def info_row(infos: Mapping[str, Any], i: int) -> dict[str, Any]:
    """Env i's entries of batched ``infos``, as the single env's ``info`` holds them (Python
    scalars, arrays, nested dicts); the keys whose mask leaves env i out are left out."""
    row: dict[str, Any] = {}
    for key, value in infos.items():
        mask = infos.get(f"_{key}")
        if mask is None or not mask[i]:
            continue
        if isinstance(value, Mapping):
            row[key] = info_row(value, i)
        elif value.ndim > 1:
            row[key] = value[i].copy()
        else:
            item = value[i]
            row[key] = item.item() if isinstance(item, np.generic) else item
    return row


def add_columns(infos: dict[str, Any], columns: Mapping[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
    """``infos`` with each of ``columns`` (one row per env) added for the envs ``mask`` marks."""
    if mask.any():
        everyone = bool(mask.all())
        for key, values in columns.items():
            infos[key] = values.copy() if everyone else masked(values, mask)
            infos[f"_{key}"] = mask.copy()
    return infos


def masked(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A copy of ``values`` with the rows ``mask`` leaves out zeroed (None in an object array), as
    Gymnasium leaves an env's missing entry."""
    out = values.copy()
    out[~mask] = None if out.dtype == object else 0
    return out


def restrict(infos: Mapping[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """Batched ``infos`` as if only the envs ``mask`` marks had given theirs (copies)."""
    everyone = bool(mask.all())
    out: dict[str, Any] = {}
    for key, value in infos.items():
        key_mask = infos.get(f"_{key}")
        if key_mask is None:
            continue  # a mask: written with its key
        if isinstance(value, Mapping):
            nested = restrict(value, mask)
            if nested:
                out[key], out[f"_{key}"] = nested, key_mask & mask
        elif everyone and key_mask.all():
            out[key], out[f"_{key}"] = value.copy(), key_mask.copy()
        elif (key_mask := key_mask & mask).any():
            out[key], out[f"_{key}"] = masked(value, key_mask), key_mask
    return out


def without_env(infos: Mapping[str, Any], i: int) -> dict[str, Any]:
    """Batched ``infos`` with env i's entries masked out, and the keys no env gives any more
    dropped (as if env i had given no info)."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        key_mask = infos.get(f"_{key}")
        if key_mask is None:
            continue  # a mask: written with its key
        key_mask = key_mask.copy()
        key_mask[i] = False
        nested = without_env(value, i) if isinstance(value, Mapping) else value
        if key_mask.any() and (not isinstance(value, Mapping) or nested):
            out[key], out[f"_{key}"] = nested, key_mask
    return out


class EpisodeInfos:
    """The batched infos that every step of an episode repeats (gait, table, frequency, mapping),
    with their float leaves also kept as one block, so that a step where every env gives them
    copies them in one operation instead of one per key (the copies are the same numbers)."""

    def __init__(self) -> None:
        self.infos: dict[str, Any] = {}
        self._paths: list[tuple[str, str | None]] = []
        self._block: np.ndarray | None = None

    def add(self, vector_env: Any, info: Mapping[str, Any], i: int) -> None:
        """Take env i's episode entries (batched by Gymnasium's own rule; its last episode's
        dropped, which may have had other keys) and re-pack the block."""
        self.infos = vector_env._add_info(without_env(self.infos, i), info, i)
        paths, leaves = [], []
        for key, value in self.infos.items():
            if key.startswith("_"):
                continue
            if isinstance(value, Mapping):
                nested = [(leaf, v) for leaf, v in value.items() if not leaf.startswith("_")]
                paths += [(key, leaf) for leaf, _ in nested]
                leaves += [v for _, v in nested]
            elif value.dtype != object:
                paths.append((key, None))
                leaves.append(value)
        every = all(self._mask(key, leaf).all() for key, leaf in paths)
        floats = every and all(leaf.dtype == np.float64 and leaf.ndim == 1 for leaf in leaves)
        self._paths, self._block = paths, np.stack(leaves) if floats and leaves else None

    def _mask(self, key: str, leaf: str | None) -> np.ndarray:
        return self.infos[f"_{key}"] if leaf is None else self.infos[key][f"_{leaf}"]

    def copy_for(self, mask: np.ndarray) -> dict[str, Any]:
        """The infos as if only the envs ``mask`` marks had given theirs (fresh arrays)."""
        if self._block is None or not mask.all():
            return restrict(self.infos, mask)
        values, masks = self._block.copy(), np.ones((len(self._paths), len(mask)), dtype=bool)
        out: dict[str, Any] = {}
        for row, (key, leaf) in enumerate(self._paths):
            container = out if leaf is None else out.setdefault(key, {})
            name = key if leaf is None else leaf
            container[name], container[f"_{name}"] = values[row], masks[row]
        for key, value in self.infos.items():
            if isinstance(value, Mapping):
                out[f"_{key}"] = self.infos[f"_{key}"].copy()
            elif key not in out and not key.startswith("_"):
                out[key], out[f"_{key}"] = value.copy(), self.infos[f"_{key}"].copy()
        return out


def add_every_column(infos: dict[str, Any], columns: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """``infos`` with every env's entry of each of ``columns`` (:func:`add_columns` for a mask of
    all envs): the 1-D float columns copied as one block, the masks cut from one block of ones."""
    floats = {
        key: row
        for row, key in enumerate(k for k, v in columns.items() if v.dtype == np.float64 and v.ndim == 1)
    }
    block = np.array([columns[key] for key in floats])
    masks = np.ones((len(columns), len(next(iter(columns.values())))), dtype=bool)
    for row, (key, values) in enumerate(columns.items()):
        infos[key] = block[floats[key]] if key in floats else values.copy()
        infos[f"_{key}"] = masks[row]
    return infos


def seeds_for(num_envs: int, seed: int | Sequence[int | None] | None) -> list[int | None]:
    """Each env's reset seed: None for all, ``seed + i`` for an int, or one given per env."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, int | np.integer):
        return [int(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed must be an int, None or one per env ({num_envs}), got {len(seeds)}: {seed!r}")
    return seeds


def check_reset_mask(mask: Any, num_envs: int, first_reset: bool) -> np.ndarray:
    """``options["reset_mask"]``, checked: a bool array of one entry per env, marking at least one
    (every env at the first reset)."""
    if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (num_envs,)):
        raise ValueError(
            f"options['reset_mask'] must be a bool numpy array of shape ({num_envs},), got {mask!r}"
        )
    if not mask.any():
        raise ValueError("options['reset_mask'] marks no env to reset")
    if first_reset and not mask.all():
        raise ValueError("the first reset resets every env: drop reset_mask (or mark every env)")
    return mask


def check_reset_only_wrappers(env: gym.Env, env_type: type) -> None:
    """Refuse an env that is not an ``env_type``, or whose wrappers change ``step`` (the vector env
    steps the envs itself, so such a wrapper would be skipped without a word)."""
    layer = env
    while isinstance(layer, gym.Wrapper):
        if type(layer).step is not gym.Wrapper.step:
            raise ValueError(
                f"{type(layer).__name__} changes step, which CPGQuadVectorEnv runs itself; pass envs whose "
                "wrappers change only reset (the TimeLimit's max_episode_steps is an argument here)"
            )
        layer = layer.env
    if not isinstance(layer, env_type):
        raise ValueError(f"CPGQuadVectorEnv runs {env_type.__name__} envs, got {type(layer).__name__}")


def check_same_step(i: int, env: gym.Env, first: gym.Env) -> None:
    """Every env needs the first one's step shape and model layout (one batched step for all)."""
    for name in ("action_mode", "control_dt", "xml_file"):
        mine, theirs = getattr(env.config, name), getattr(first.config, name)
        if mine != theirs:
            raise ValueError(
                f"every env of a CPGQuadVectorEnv needs the same {name}: env {i} has {mine!r}, env 0 {theirs!r}"
            )
    if (env.terrain is None) != (first.terrain is None):
        has = {"env 0": first.terrain is not None, f"env {i}": env.terrain is not None}
        described = ", ".join(
            f"{name} {'has terrain' if t else 'the MJCF floor (terrain=None)'}" for name, t in has.items()
        )
        raise ValueError(
            f"every env of a CPGQuadVectorEnv needs the same model layout, with terrain or without: "
            f"{described}; give every env terrain (terrain={{'kind': 'flat'}} is level ground) or none"
        )
    if env.render_mode is not None:
        raise ValueError(
            f"CPGQuadVectorEnv renders nothing (env {i} has render_mode={env.render_mode!r}); render one "
            "env with gym.make('CPGQuad-v0', render_mode='rgb_array')"
        )


__all__ = [
    "AUTORESET_MODES",
    "EpisodeInfos",
    "add_columns",
    "add_every_column",
    "check_reset_mask",
    "check_reset_only_wrappers",
    "check_same_step",
    "check_vector_settings",
    "default_num_threads",
    "info_row",
    "masked",
    "restrict",
    "seeds_for",
    "without_env",
]
