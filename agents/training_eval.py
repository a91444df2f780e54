"""Deterministic evaluations of a policy during training: one evaluation's figures, the rule that
keeps the best one, and the record of the best beside its checkpoint (``best/evaluation.yaml``).

The episodes are run and scored by :func:`cpg_env.lab.evaluation.evaluate` (the comparison's and the
benchmark's loop), and "kept its gait" is :func:`cpg_env.lab.benchmark.gait_kept`; the rule itself
is documented where the setting is, :class:`agents.config_schema.EvalConfig`.
"""

from __future__ import annotations

import math
import pickle
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.vec_env import VecNormalize

from agents.config import EnvConfig
from agents.run_folders import EVALUATIONS_FILE
from cpg_env.core.yaml_loader import parse_yaml
from cpg_env.lab.benchmark import gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import Agent, NamedAgent, default_warmup_s

BEST_RECORD_FILE = "evaluation.yaml"
"""The file in ``best/`` that holds the evaluation which made it the best."""
EVALUATION_COLUMNS: tuple[str, ...] = (
    "timesteps",
    "episodes",
    "speed_m_s",
    "falls",
    "footfall_fidelity",
    "legs_entrained",
    "gait_kept",
    "return",
    "qualifies",
    "best",
)
"""evaluations.csv's columns: the :class:`Evaluation` figures, whether it met the rule, whether it
became the best (footfall columns are empty in direct mode, which runs no CPG)."""


@dataclass(frozen=True)
class Evaluation:
    """One evaluation: the policy at ``timesteps`` env steps, deterministic, one episode per (gait, seed)."""

    timesteps: int
    episodes: int
    speed_m_s: float
    """Mean forward speed over the episodes."""
    falls: int
    """Episodes that ended in a fall."""
    footfall_fidelity: float
    """Share of the episodes whose feet were entrained on the gait table (nan: footfalls not scored)."""
    legs_entrained: float
    """Mean legs entrained (of 4) per episode (nan: footfalls not scored)."""
    gait_kept: float
    """Share of the episodes that kept their gait: entrained, upright, duties at least the gait's
    ``min_duty`` (nan: footfalls not scored)."""
    episode_return: float
    """Mean episode return (the env's reward, not normalised)."""
    footfalls_scored: bool
    """Whether the episodes ran a CPG whose cycle the footfalls are scored on (not in direct mode)."""
    per_gait: dict[str, dict[str, float]] = field(default_factory=dict)
    """Gait -> its speed_m_s, falls and gait_kept, for runs on several gaits."""

    @classmethod
    def from_rows(cls, timesteps: int, rows: Sequence[Mapping[str, Any]]) -> Evaluation:
        """The evaluation of :func:`cpg_env.lab.evaluation.evaluate`'s rows."""
        if not rows:
            raise ValueError("an evaluation needs at least one episode")
        scored = all(str(r["generator"]) != "none" for r in rows)

        def mean(key: str) -> float:
            return float(np.mean([float(r[key]) for r in rows]))

        def kept(group: Sequence[Mapping[str, Any]]) -> float:
            return float(np.mean([gait_kept(r, str(r["gait"])) for r in group])) if scored else math.nan

        gaits = list(dict.fromkeys(str(r["gait"]) for r in rows))
        per_gait = {}
        if len(gaits) > 1:
            for gait in gaits:
                group = [r for r in rows if r["gait"] == gait]
                per_gait[gait] = {
                    "speed_m_s": float(np.mean([float(r["mean_speed_m_s"]) for r in group])),
                    "falls": float(sum(bool(r["fell"]) for r in group)),
                    "gait_kept": kept(group),
                }
        return cls(
            timesteps=int(timesteps),
            episodes=len(rows),
            speed_m_s=mean("mean_speed_m_s"),
            falls=int(sum(bool(r["fell"]) for r in rows)),
            footfall_fidelity=mean("entrained") if scored else math.nan,
            legs_entrained=mean("legs_entrained") if scored else math.nan,
            gait_kept=kept(rows),
            episode_return=mean("episode_reward"),
            footfalls_scored=scored,
            per_gait=per_gait,
        )

    @property
    def qualifies(self) -> bool:
        """The rule's condition: no episode fell and, where footfalls are scored, every one kept its gait."""
        return self.falls == 0 and (not self.footfalls_scored or self.gait_kept == 1.0)

    def better_than(self, best: Evaluation | None) -> bool:
        """Whether this evaluation replaces ``best`` (None: there is none yet) by the rule: it
        qualifies, and is strictly faster than ``best``."""
        return self.qualifies and (best is None or self.speed_m_s > best.speed_m_s)

    def scalars(self) -> dict[str, float]:
        """The ``eval/*`` logger scalars (footfall ones only where scored; per gait on several)."""
        values = {
            "eval/speed_m_s": self.speed_m_s,
            "eval/falls": float(self.falls),
            "eval/return": self.episode_return,
        }
        if self.footfalls_scored:
            values |= {
                "eval/footfall_fidelity": self.footfall_fidelity,
                "eval/legs_entrained": self.legs_entrained,
                "eval/gait_kept": self.gait_kept,
            }
        for gait, figures in self.per_gait.items():
            values |= {f"eval/{gait}/{key}": value for key, value in figures.items() if math.isfinite(value)}
        return values

    def row(self, best: bool) -> dict[str, Any]:
        """The evaluations.csv row (``best``: it became the best checkpoint)."""

        def cell(value: float) -> float | str:
            return round(value, 6) if math.isfinite(value) else ""

        return {
            "timesteps": self.timesteps,
            "episodes": self.episodes,
            "speed_m_s": cell(self.speed_m_s),
            "falls": self.falls,
            "footfall_fidelity": cell(self.footfall_fidelity),
            "legs_entrained": cell(self.legs_entrained),
            "gait_kept": cell(self.gait_kept),
            "return": cell(self.episode_return),
            "qualifies": int(self.qualifies),
            "best": int(best),
        }

    def to_yaml(self) -> str:
        """The record written beside the best checkpoint (:func:`read_best` reads it back)."""
        header = (
            "# The evaluation that made this the run's best checkpoint (agents/training_eval.py): the\n"
            "# fastest in which no episode fell and every one kept its gait (agents.config_schema.EvalConfig).\n"
        )
        data = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}
        return header + yaml.safe_dump(data, sort_keys=False)

    @classmethod
    def from_yaml(cls, text: str, where: str) -> Evaluation:
        """An evaluation read back from :meth:`to_yaml`'s text (``where`` names it in errors)."""
        data = parse_yaml(text, where, "evaluation record")
        names = [f for f in cls.__dataclass_fields__]
        if not isinstance(data, dict) or sorted(data) != sorted(names):
            keys = sorted(data) if isinstance(data, dict) else type(data).__name__
            raise ValueError(f"{where} is not an evaluation record: expected the keys {names}, got {keys}")
        return cls(**{k: (math.nan if v is None else v) for k, v in data.items()})


def training_gaits(env_cfg: EnvConfig) -> tuple[str, ...]:
    """The gaits a run trains on, which its evaluations run: ``multi_gait``'s, or its one gait."""
    return tuple(env_cfg.multi_gait) or (env_cfg.gait,)


def evaluate_policy(agent: Agent, env_cfg: EnvConfig, seeds: Sequence[int], timesteps: int) -> Evaluation:
    """Run ``agent`` deterministically for one episode per seed on each of the run's gaits, in the
    run's env settings, and score the episodes (the warm-up left out as in training's verdict:
    :func:`cpg_env.lab.rollout.default_warmup_s` of the episode length)."""
    named = NamedAgent(agent, "eval", env_cfg.env_kwargs())
    warmup = default_warmup_s(env_cfg.time_limit_s)
    rows: list[dict[str, Any]] = []
    for gait in training_gaits(env_cfg):
        rows += evaluate(named, {"gait": gait}, len(seeds), list(seeds), warmup_s=warmup).rows
    return Evaluation.from_rows(timesteps, rows)


def frozen_statistics(vec_normalize: VecNormalize) -> VecNormalize:
    """A copy of training's VecNormalize statistics as they are now, detached from its envs and
    frozen (``training=False``, ``norm_reward=False``): what a checkpoint saved now would load as.
    A copy, so that evaluating never touches the statistics training goes on updating."""
    frozen = pickle.loads(pickle.dumps(vec_normalize))  # VecNormalize pickles without its venv
    frozen.training = False
    frozen.norm_reward = False
    return frozen


def read_best(best_dir: Path) -> Evaluation | None:
    """The evaluation recorded in a run's ``best/`` (None: the run has no best checkpoint yet)."""
    path = Path(best_dir) / BEST_RECORD_FILE
    if not path.is_file():
        return None
    return Evaluation.from_yaml(path.read_text(), str(path))


__all__ = [
    "BEST_RECORD_FILE",
    "EVALUATIONS_FILE",
    "EVALUATION_COLUMNS",
    "Evaluation",
    "evaluate_policy",
    "frozen_statistics",
    "read_best",
    "training_gaits",
]
