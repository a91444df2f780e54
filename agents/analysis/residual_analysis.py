"""What a residual policy learned: how much of its gain a fixed action or a phase schedule keeps.

A residual policy sees the whole state. If its action were a constant, or a function of the CPG's
phase alone, an open-loop schedule would do as well and no learning would be needed at run time.
Three measurements tell:

1. **The mean action, held constant**: the policy's mean action over its own evaluation episodes,
   sent at every step.
2. **The phase-binned mean, replayed open loop**: the mean action in each of ``n_bins`` bins of
   the LF-oscillator phase, sent according to the phase alone.
3. **The spread of each action dimension**, and the share of its variance that the phase explains
   (R^2 of the phase-binned mean; 1: a pure phase schedule, 0: nothing to do with the phase).

Each replay is scored like every agent (:func:`cpg_env.lab.evaluation.evaluate`), on the same seeds,
with the policy's own env settings; ``share_of_gain`` is its speed gain over the hand-tuned CPG
as a fraction of the policy's own gain.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from agents.analysis.baselines import CPGBaseline
from agents.analysis.comparison import CPG, ActionRecorder, baseline_env_kwargs
from agents.pretrained import as_agent
from agents.residual_ppo import ResidualPolicyAgent
from cpg_env.batch.tables import MISSING, Column, column, formatted, from_row, markdown_table
from cpg_env.core.env import OBSERVATION_SLICES
from cpg_env.lab.benchmark import gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.rollout import NamedAgent, default_warmup_s
from cpg_env.viz.plots import new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

PHASE_ROWS = OBSERVATION_SLICES["oscillator_phase_cos_sin"]
"""Observation rows holding cos and sin of the LF-oscillator phase."""
ACTION_NAMES: tuple[str, ...] = tuple(
    f"{kind}_{leg}" for kind in ("offset", "scale") for leg in ("LF", "LH", "RH", "RF")
)


def observed_phase(observation: np.ndarray) -> float:
    """The oscillator phase in [0, 2 pi) an observation holds."""
    cos, sin = observation[PHASE_ROWS]
    return math.atan2(float(sin), float(cos)) % (2.0 * math.pi)


def phase_bin(phase_rad: float, n_bins: int) -> int:
    """Which of ``n_bins`` equal bins of [0, 2 pi) ``phase_rad`` falls in."""
    return min(int(phase_rad / (2.0 * math.pi) * n_bins), n_bins - 1)


class PhaseActionRecorder(ActionRecorder):
    """The comparison's action recorder, pairing each action with the phase of the observation it
    answered (an action answers the observation before its step, not the one after)."""

    def __init__(self) -> None:
        super().__init__()
        self.phases: list[float] = []
        self._phase = math.nan

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """The first action answers the reset observation."""
        self._phase = observed_phase(observation)

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Keep (phase the action was chosen at, action); the next action answers this observation."""
        super().record_step(env, observation, action, reward, info)
        self.phases.append(self._phase)
        self._phase = observed_phase(observation)


class ConstantAction:
    """An agent that sends one fixed residual action at every step."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = np.asarray(action, dtype=np.float32).copy()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """The fixed action."""
        return self.action.copy(), state


class PhaseSchedule:
    """An agent that sends the mean action of the observed phase's bin (open loop in the phase)."""

    def __init__(self, table: np.ndarray) -> None:
        self.table = np.asarray(table, dtype=np.float32).copy()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """The bin's action for the phase in ``observation``."""
        return self.table[phase_bin(observed_phase(np.asarray(observation)), len(self.table))].copy(), state


@dataclass(frozen=True)
class ActionSpread:
    """One action dimension over the policy's evaluation steps."""

    name: str
    mean: float
    std: float
    phase_r2: float
    """Share of the variance the phase-binned mean explains (nan if the action never varies)."""


def phase_binned(phases: np.ndarray, actions: np.ndarray, n_bins: int) -> np.ndarray:
    """(n_bins, action_dim) mean action per phase bin (a bin with no sample takes the overall mean)."""
    bins = np.array([phase_bin(p, n_bins) for p in phases])
    table = np.tile(actions.mean(axis=0), (n_bins, 1))
    for b in range(n_bins):
        if np.any(bins == b):
            table[b] = actions[bins == b].mean(axis=0)
    return table


def action_spread(phases: np.ndarray, actions: np.ndarray, n_bins: int) -> list[ActionSpread]:
    """Per dimension: mean, std, and the R^2 of the phase-binned mean."""
    table = phase_binned(phases, actions, n_bins)
    predicted = table[[phase_bin(p, n_bins) for p in phases]]
    total = actions.var(axis=0)
    residual = (actions - predicted).var(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        r2 = np.where(total > 0, 1.0 - residual / total, np.nan)
    return [
        ActionSpread(name, float(m), float(s), float(r))
        for name, m, s, r in zip(ACTION_NAMES, actions.mean(axis=0), actions.std(axis=0), r2, strict=True)
    ]


@dataclass(frozen=True)
class ResidualAnalysis:
    """The policy, its two open-loop replays and the CPG, scored on the same seeds."""

    gait: str
    seeds: tuple[int, ...]
    rows: list[dict[str, Any]]
    """Every episode of every agent (``agent``: policy, mean_action, phase_schedule, cpg)."""
    spread: list[ActionSpread]
    mean_action: np.ndarray
    phase_table: np.ndarray
    """(n_bins, 8) phase-binned mean action."""

    def summary(self) -> list[dict[str, Any]]:
        """Per agent: speed, falls, episodes that kept the gait, footfall score, share of the gain."""
        speeds = {}
        out = []
        for agent in ("policy", "mean_action", "phase_schedule", CPG):
            group = [r for r in self.rows if r["agent"] == agent]
            speeds[agent] = float(np.mean([float(r["mean_speed_m_s"]) for r in group]))
            out.append(
                {
                    "agent": agent,
                    "speed_m_s": speeds[agent],
                    "falls": int(sum(bool(r["fell"]) for r in group)),
                    "kept": int(sum(gait_kept(r, self.gait) for r in group)),
                    "episodes": len(group),
                    "footfall_score": float(np.nanmean([float(r["footfall_score"]) for r in group])),
                }
            )
        gain = speeds["policy"] - speeds[CPG]
        for s in out:
            s["share_of_gain"] = (s["speed_m_s"] - speeds[CPG]) / gain if gain > 0 else math.nan
        return out


def analyse_residual(
    policy: ResidualPolicyAgent,
    gait: str | None = None,
    seeds: Sequence[int] = range(100, 110),
    episode_s: float = 20.0,
    n_bins: int = 20,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> ResidualAnalysis:
    """Evaluate ``policy``, fit its constant and phase-binned replays, evaluate those and the CPG."""
    if n_bins < 1:
        raise ValueError(f"n_bins must be >= 1, got {n_bins!r}")
    env_cfg = policy.config.env
    if env_cfg.action_mode != "residual":
        raise ValueError(
            f"only a residual policy has a CPG phase to replay against, got {env_cfg.action_mode!r}"
        )
    if gait is None:
        if env_cfg.multi_gait:
            raise ValueError(f"the policy was trained on several gaits {list(env_cfg.multi_gait)}; name one")
        gait = env_cfg.gait
    seeds = tuple(int(s) for s in seeds)
    episode = {"gait": gait, "time_limit_s": float(episode_s)}
    warmup = default_warmup_s(episode_s)
    pinned = env_cfg.env_kwargs()

    def run(agent: Any, kwargs: Mapping[str, Any], recorder: PhaseActionRecorder | None = None) -> list[dict]:
        result = evaluate(
            agent, kwargs, len(seeds), seeds, warmup_s=warmup, recorder=recorder, on_episode=on_episode
        )
        return result.rows

    recorder = PhaseActionRecorder()
    rows = run(as_agent(policy, "policy"), episode, recorder)
    phases, actions = np.array(recorder.phases), np.stack(recorder.actions)
    mean_action = actions.mean(axis=0)
    table = phase_binned(phases, actions, n_bins)
    rows += run(NamedAgent(ConstantAction(mean_action), "mean_action", pinned), episode)
    rows += run(NamedAgent(PhaseSchedule(table), "phase_schedule", pinned), episode)
    rows += run(CPGBaseline(), baseline_env_kwargs(env_cfg) | episode)
    return ResidualAnalysis(gait, seeds, rows, action_spread(phases, actions, n_bins), mean_action, table)


REPLAY_COLUMNS: tuple[Column, ...] = (
    column("agent", "agent"),
    Column("speed (m/s)", formatted("speed_m_s", ".3f")),
    Column(
        "share of the policy's gain",
        from_row(
            lambda s: MISSING if s["agent"] in ("policy", CPG) else f"{100 * s['share_of_gain']:+.0f} %"
        ),
    ),
    Column("falls", from_row(lambda s: f"{s['falls']}/{s['episodes']}")),
    Column("kept the gait", from_row(lambda s: f"{s['kept']}/{s['episodes']}")),
    Column("footfall score", formatted("footfall_score", ".3f")),
)
"""The replays against the policy (:meth:`ResidualAnalysis.summary`), one line per agent."""
SPREAD_COLUMNS: tuple[Column, ...] = (
    column("dimension", "name"),
    Column("mean a", formatted("mean", "+.3f")),
    Column("std a", formatted("std", ".3f")),
    Column("variance explained by the phase", formatted("phase_r2", ".2f")),
)
"""The per-dimension spread (:class:`ActionSpread`), one line per action dimension."""


def analysis_markdown(analysis: ResidualAnalysis) -> str:
    """The two tables: replays against the policy, and the per-dimension spread."""
    spread = [asdict(d) for d in analysis.spread]
    return (
        markdown_table(analysis.summary(), REPLAY_COLUMNS) + "\n\n" + markdown_table(spread, SPREAD_COLUMNS)
    )


def analysis_figure(analysis: ResidualAnalysis) -> Figure:
    """The phase-binned mean action of every dimension over the cycle (the open-loop schedule)."""
    fig = new_figure(figsize=(8.0, 4.2))
    axes = fig.subplots(1, 2, sharey=True)
    n_bins = len(analysis.phase_table)
    centres = (np.arange(n_bins) + 0.5) / n_bins
    for k, name in enumerate(ACTION_NAMES):
        ax = axes[0] if name.startswith("offset") else axes[1]
        spread = analysis.spread[k]
        ax.plot(centres, analysis.phase_table[:, k], label=f"{name[-2:]} (R² {spread.phase_r2:.2f})")
    for ax, kind in zip(axes, ("offset", "scale"), strict=True):
        ax.set_title(f"{kind} residual by phase")
        ax.set_xlabel("LF oscillator phase (cycles)")
        ax.axhline(0.0, color="black", lw=0.5)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean action a (±1 = limit)")
    fig.suptitle(f"{analysis.gait}: the residual's phase-binned mean action")
    fig.tight_layout()
    return fig
