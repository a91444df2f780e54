"""What a residual could do against kicks at best: every constant posture on the kick ladder's rung.

A residual policy moves only the hips' offsets and scales (the knees are springs, and no joint
moves a leg sideways), so what it can do against a sideways kick is bounded by what some
setting of those eight numbers can do. This module runs every *posture* — the front and hind
offsets and the front and hind scales each at -1, 0 or +1 of the residual's range, 81 in all —
through the robustness benchmark's kicks, either held for the whole episode (a robot that
expects kicks) or taken only for ``react_s`` after each kick lands, starting at the next control
step, the soonest a policy that sees the kick could act. How many episodes each survives, and at
what speed, bounds the two ways a residual could survive: by a posture held in advance, which
costs its flat-ground speed, or by a reaction after the kick.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import cpg_env
from cpg_env.batch.executor import Executor, SerialExecutor
from cpg_env.batch.tables import group_rows
from cpg_env.core.gaits import LEGS
from cpg_env.lab.recovery import FIRST_KICK_S, KICK_EVERY_S

POSTURE_LEVELS: tuple[float, ...] = (-1.0, 0.0, 1.0)
"""Each of a posture's four numbers, as a share of the residual's range."""

Posture = tuple[float, float, float, float]
"""(front offset, hind offset, front scale, hind scale), each in [-1, 1] of the residual's range."""

_FRONT = [LEGS.index("LF"), LEGS.index("RF")]
_HIND = [LEGS.index("LH"), LEGS.index("RH")]


def posture_action(posture: Posture) -> np.ndarray:
    """The residual action (8,) of a posture: both front legs alike, both hind legs alike."""
    front_offset, hind_offset, front_scale, hind_scale = posture
    action = np.zeros(8)
    action[_FRONT], action[_HIND] = front_offset, hind_offset
    action[[4 + i for i in _FRONT]], action[[4 + i for i in _HIND]] = front_scale, hind_scale
    return action


def all_postures(levels: Sequence[float] = POSTURE_LEVELS) -> list[Posture]:
    """Every posture on ``levels`` (81 on the default three levels), the zero posture among them."""
    return [tuple(float(v) for v in p) for p in itertools.product(levels, repeat=4)]


@dataclass(frozen=True)
class PostureEpisode:
    """One episode of one posture (a task of :func:`posture_episode`)."""

    posture: Posture
    gait: str
    size_m_s: float
    seed: int
    episode_s: float
    react_s: float | None = None


def posture_episode(task: PostureEpisode) -> dict[str, Any]:
    """The episode's row: the posture, whether the robot stood to the end, and its mean speed."""
    pushes = (
        {"interval_s": KICK_EVERY_S, "size_m_s": task.size_m_s, "first_s": FIRST_KICK_S}
        if task.size_m_s > 0.0
        else None
    )
    env = cpg_env.make(
        gait=task.gait, time_limit_s=float(task.episode_s), pushes=pushes, disable_env_checker=True
    )
    base = env.unwrapped
    posture, rest = posture_action(task.posture), np.zeros(8)
    _, info = env.reset(seed=int(task.seed))
    x0, steps, since_kick_s, terminated = info["x_position"], 0, np.inf, False
    action = posture if task.react_s is None else rest
    while True:
        _, _, terminated, truncated, info = env.step(action)
        steps += 1
        if task.react_s is not None:
            since_kick_s = 0.0 if np.any(info.get("push_dv", 0.0)) else since_kick_s + base.dt
            action = posture if since_kick_s < task.react_s else rest
        if terminated or truncated:
            break
    env.close()
    return {
        "posture": task.posture,
        "gait": task.gait,
        "size_m_s": task.size_m_s,
        "react_s": task.react_s,
        "seed": task.seed,
        "stood": not terminated,
        "speed_m_s": (info["x_position"] - x0) / (steps * base.dt),
    }


def kick_postures(
    gait: str,
    size_m_s: float,
    seeds: Sequence[int],
    episode_s: float,
    react_s: float | None = None,
    postures: Sequence[Posture] | None = None,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Every posture (or ``postures``) on every seed of the kick rung ``size_m_s`` (0: no kicks):
    one row per episode, held all episode (``react_s`` None) or taken for ``react_s`` after each kick."""
    if react_s is not None and not react_s > 0.0:
        raise ValueError(f"react_s must be a time > 0 in s, or None to hold the posture, got {react_s!r}")
    tasks = [
        PostureEpisode(p, gait, float(size_m_s), int(s), float(episode_s), react_s)
        for p in (all_postures() if postures is None else postures)
        for s in seeds
    ]
    return list((executor or SerialExecutor()).imap(posture_episode, tasks))


def posture_summary(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per posture: episodes stood out of those run and the mean speed, most stood first
    (then fastest)."""
    out = [
        {
            "posture": posture,
            "stood": sum(r["stood"] for r in group),
            "episodes": len(group),
            "speed_m_s": float(np.mean([r["speed_m_s"] for r in group])),
        }
        for (posture,), group in group_rows(rows, ("posture",)).items()
    ]
    return sorted(out, key=lambda r: (-r["stood"], -r["speed_m_s"]))


__all__ = [
    "POSTURE_LEVELS",
    "Posture",
    "PostureEpisode",
    "all_postures",
    "kick_postures",
    "posture_action",
    "posture_episode",
    "posture_summary",
]
