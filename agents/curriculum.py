"""A terrain curriculum for robust residual training, as legged_gym's: each env climbs to harder
ground and harder kicks while its robot keeps its feet, and steps down when it falls.

:class:`TerrainCurriculum` wraps one env and draws each episode's ground at reset (a slope, rough
ground or steps, the strength at most its ``level`` times the hardest), from a generator seeded
once, and, where the env has random kicks, caps their size at the same share of the largest
(kicks of up to 2 m/s from the first episode taught a warm-started pace to fall: its open loop
falls at 1 m/s); it changes nothing but ``reset``, so it runs inside the native vector env too.
:class:`TerrainCurriculumCallback` moves each env's level after each of its episodes (up when
the episode ran to its time limit, down when it fell) and logs the mean as ``curriculum/level``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from cpg_env.core.checks import real_number

HARDEST: dict[str, dict[str, float]] = {
    "slope": {"slope_deg": 10.0},
    "rough": {"roughness_m": 0.04},
    "steps": {"step_height_m": 0.04},
}
"""Each kind of ground at level 1: the top of the robustness benchmark's ladders."""
LEVEL_STEP = 0.05
"""How far one episode moves an env's level (20 clean episodes from flat to the hardest)."""


class TerrainCurriculum(gym.Wrapper):
    """Each episode on ground drawn at reset: a kind of :data:`HARDEST`, its strength uniform in
    [0, level] times the hardest (slopes up or down); random kicks, if the env has them, of sizes
    within the env's range shrunk to ``low + level * (high - low)``.

    The draws come from the wrapper's own generator, seeded by a seeded reset with that seed (as
    Gymnasium seeds ``np_random``; unseeded, it is seeded from fresh entropy), so the env's own
    draws stay as they are. The env must be made with terrain (``terrain={"kind": "flat"}`` builds
    its heightfield); a ``terrain`` or ``pushes`` reset option given by the caller wins.
    """

    def __init__(self, env: gym.Env, level: float = 0.0) -> None:
        super().__init__(env)
        if getattr(env.unwrapped.config, "terrain", None) is None:
            raise ValueError(
                "TerrainCurriculum needs an env made with terrain (e.g. terrain={'kind': 'flat'}), "
                "whose heightfield each episode reshapes"
            )
        self._rng: np.random.Generator | None = None
        self.level = check_level(level)
        """The hardest ground this env draws, as a share of :data:`HARDEST` (0: flat)."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Draw this episode's ground, then reset on it."""
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        options = dict(options or {})
        kind = str(self._rng.choice(list(HARDEST)))
        strength = float(self._rng.uniform(0.0, self.level))
        terrain = {"kind": kind} | {key: strength * value for key, value in HARDEST[kind].items()}
        if kind == "slope" and self._rng.uniform() < 0.5:
            terrain["slope_deg"] = -terrain["slope_deg"]
        options.setdefault("terrain", terrain)
        pushes = self.env.unwrapped.config.pushes
        if pushes is not None and not pushes.kicks:
            low, high = pushes.size_m_s
            options.setdefault(
                "pushes",
                {
                    "interval_s": pushes.interval_s,
                    "size_m_s": (low, low + self.level * (high - low)),
                    "first_s": pushes.first_s,
                },
            )
        return self.env.reset(seed=seed, options=options)

    def set_level(self, level: float) -> None:
        """Draw the next episodes' ground up to ``level`` (in [0, 1])."""
        self.level = check_level(level)


def check_level(level: object) -> float:
    """``level`` as a float in [0, 1], or a ValueError naming it."""
    number = real_number("a curriculum level", level, "a number in [0, 1]")
    if not (math.isfinite(number) and 0.0 <= number <= 1.0):
        raise ValueError(f"a curriculum level must be a number in [0, 1], got {level!r}")
    return number


class TerrainCurriculumCallback(BaseCallback):
    """After each env's episode: its level up :data:`LEVEL_STEP` if it ran to its time limit,
    down as much if it fell; the mean level logged as ``curriculum/level``."""

    def __init__(self, step: float = LEVEL_STEP, verbose: int = 0) -> None:
        super().__init__(verbose)
        if not (math.isfinite(step) and 0.0 < step <= 1.0):
            raise ValueError(f"the curriculum's level step must lie in (0, 1], got {step!r}")
        self.step = step
        self.levels: np.ndarray | None = None

    def _on_training_start(self) -> None:
        self.levels = np.array(self.training_env.get_attr("level"), dtype=float)

    def _on_step(self) -> bool:
        dones, infos = self.locals["dones"], self.locals["infos"]
        for i in np.flatnonzero(dones).tolist():
            fell = infos[i].get("termination_reason") is not None
            self.levels[i] = min(1.0, max(0.0, self.levels[i] + (-self.step if fell else self.step)))
            self.training_env.env_method("set_level", float(self.levels[i]), indices=[i])
        self.logger.record("curriculum/level", float(self.levels.mean()))
        return True


__all__ = ["HARDEST", "LEVEL_STEP", "TerrainCurriculum", "TerrainCurriculumCallback", "check_level"]
