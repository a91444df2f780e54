"""Fine-tuning: a new run that starts from a trained policy instead of a fresh one.

A robust residual starts from the flat-ground policy of its gait (``train.init_from:
pretrained``): that policy already runs the gait faster than the hand-tuned CPG, and from a
fresh policy the perturbations taught the first robust residuals to survive by walking slower
(docs/robustness.md). The new run takes the policy's weights (its log std included) and its
VecNormalize statistics, so the first rollouts act exactly as the source policy does, and then
trains as any run does, counting its steps from 0.
"""

from __future__ import annotations

import copy
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from agents.config import Config, ConfigError
from agents.pretrained import PRETRAINED_DIR, list_pretrained
from agents.run_folders import find_checkpoint
from agents.runs import load_checkpoint

PRETRAINED = "pretrained"
"""The ``train.init_from`` value that names the shipped flat policy of the run's gait."""


def init_checkpoint(config: Config, pretrained_root: str | Path = PRETRAINED_DIR) -> Path | None:
    """The checkpoint folder ``config.train.init_from`` names (None when it is unset), or a
    ConfigError naming the value and what it could be."""
    source = config.train.init_from
    if source is None:
        return None
    if source != PRETRAINED:
        try:
            return find_checkpoint(source)
        except FileNotFoundError as error:
            raise ConfigError(f"train.init_from={source!r}: {error}") from None
    if config.env.multi_gait or config.env.action_mode != "residual":
        raise ConfigError(
            f"train.init_from={PRETRAINED!r} means the shipped flat residual policy of the run's one gait; "
            f"this run has action_mode={config.env.action_mode!r} and multi_gait={list(config.env.multi_gait)}. "
            "Give a run or checkpoint folder, or init_from: null (--init-from none) for a fresh policy"
        )
    shipped = list_pretrained(pretrained_root)
    if config.env.gait not in shipped:
        raise ConfigError(
            f"train.init_from={PRETRAINED!r}: no flat pretrained policy for gait {config.env.gait!r} in "
            f"{pretrained_root}; gaits that have one: {', '.join(shipped) or 'none'}. Train and install "
            "one first, give a run or checkpoint folder, or init_from: null (--init-from none)"
        )
    return shipped[config.env.gait]


def warm_start(model: PPO, vec_normalize: VecNormalize, checkpoint: Path) -> None:
    """Give ``model`` the policy of ``checkpoint`` and ``vec_normalize`` its observation and return
    statistics, or a ConfigError naming what does not match (spaces, network shapes)."""
    source, source_normalize = load_checkpoint(checkpoint)
    for what in ("observation_space", "action_space"):
        theirs, ours = getattr(source, what), getattr(model, what)
        if theirs.shape != ours.shape:
            raise ConfigError(
                f"train.init_from: {checkpoint} has an {what} of shape {theirs.shape}, this run {ours.shape}"
            )
    theirs = {name: tuple(p.shape) for name, p in source.policy.state_dict().items()}
    ours = {name: tuple(p.shape) for name, p in model.policy.state_dict().items()}
    if theirs != ours:
        raise ConfigError(
            f"train.init_from: {checkpoint}'s policy network differs from this run's "
            f"(its layers {_layer_shapes(theirs)}, this run's {_layer_shapes(ours)}); set ppo.net_arch "
            "and ppo.activation as the source run had them"
        )
    model.policy.load_state_dict(source.policy.state_dict())
    vec_normalize.obs_rms = copy.deepcopy(source_normalize.obs_rms)
    vec_normalize.ret_rms = copy.deepcopy(source_normalize.ret_rms)


def _layer_shapes(shapes: dict[str, tuple[int, ...]]) -> list[tuple[int, ...]]:
    return [shape for name, shape in shapes.items() if name.endswith("weight")]


__all__ = ["PRETRAINED", "init_checkpoint", "warm_start"]
