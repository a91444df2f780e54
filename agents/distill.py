"""One policy for every gait, distilled from the per-gait policies with DAgger.

PPO on all nine gaits at once trades one gait's residual against another's: trained that way,
the multi-gait policy kept pace on none of its episodes and ran slower there than the CPG it
corrects (README). The per-gait policies already keep their gaits. So this student learns to act
as each gait's own policy acts, from the same observation, which carries the gait's encoding.
A gait without a shipped policy has the zero residual, the hand-tuned CPG, as its teacher.

DAgger (Ross, Gordon and Bagnell, 2011): the first round's episodes are driven by the teachers,
and every later round's by the student, while each teacher labels every observation on its
gait with its own action. The data is aggregated over rounds. So the student is trained on the
states its own mistakes lead to, not only on the teachers' states.

The student is an SB3 PPO policy with VecNormalize statistics, saved in the run-folder layout, so
:func:`agents.pretrained.install_pretrained` and ``load_pretrained("multi_gait")`` treat it like
any trained run. Its mean-action network is fitted by least squares to the teachers' actions;
the value network and the exploration std are left as built.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from agents.config import Config
from agents.residual_ppo import (
    ResidualPolicyAgent,
    build_model,
    make_env,
    make_vec_env,
    normalize,
)
from agents.runs import checkpoint_dir, new_run_dir, record_session, save_checkpoint

DISTILL_FILE = "distill.txt"


@dataclass(frozen=True)
class DistillSettings:
    """How much data and fitting the distillation gets."""

    rounds: int = 4
    """DAgger rounds: the first driven by the teachers, the rest by the student."""
    episodes_per_gait: int = 2
    """Episodes per gait and round."""
    episode_s: float = 20.0
    epochs: int = 20
    """Passes over the aggregated data after each round."""
    batch_size: int = 256
    learning_rate: float = 1e-3
    seed: int = 0
    """Episode seeds are seed + 1000 * round + 100 * gait index + episode."""

    def __post_init__(self) -> None:
        for name in ("rounds", "episodes_per_gait", "epochs", "batch_size"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"DistillSettings.{name} must be an int >= 1, got {value!r}")
        if not (self.episode_s > 0 and self.learning_rate > 0):
            raise ValueError(
                f"episode_s and learning_rate must be > 0, got {self.episode_s!r} and {self.learning_rate!r}"
            )


def _policy_mean(model, obs: torch.Tensor) -> torch.Tensor:
    policy = model.policy
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def _fit(model, x: np.ndarray, y: np.ndarray, settings: DistillSettings, rng: np.random.Generator) -> float:
    """Least squares of the policy's mean action on (normalised obs, teacher action); the last epoch's loss."""
    policy = model.policy
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    optimiser = torch.optim.Adam(params, lr=settings.learning_rate)
    xs, ys = torch.as_tensor(x, dtype=torch.float32), torch.as_tensor(y, dtype=torch.float32)
    loss_sum = 0.0
    for _ in range(settings.epochs):
        order = torch.as_tensor(rng.permutation(len(xs)))
        loss_sum, batches = 0.0, 0
        for start in range(0, len(xs), settings.batch_size):
            batch = order[start : start + settings.batch_size]
            loss = torch.mean((_policy_mean(model, xs[batch]) - ys[batch]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            loss_sum, batches = loss_sum + float(loss.detach()), batches + 1
        loss_sum /= batches
    return loss_sum


def distill(
    config: Config,
    teachers: Mapping[str, ResidualPolicyAgent | None],
    settings: DistillSettings | None = None,
    command: str = "",
    log: Callable[[str], None] = print,
) -> Path:
    """Distil ``teachers`` (gait -> policy, None: the zero residual) into one policy for
    ``config.env.multi_gait``; return its run folder."""
    settings = settings or DistillSettings()
    gaits: Sequence[str] = config.env.multi_gait
    if not gaits:
        raise ValueError("distill needs a multi-gait config (env.multi_gait)")
    missing = sorted(set(gaits) - set(teachers))
    if missing:
        raise ValueError(f"no teacher for {missing}; pass None for the zero residual")
    started = time.perf_counter()
    run_dir = new_run_dir(config)
    record_session(run_dir, config, command)
    # the config's own vectorisation, so that the PPO it builds is the one training would build
    vec_normalize = normalize(make_vec_env(config.env, seed=settings.seed), config)
    vec_normalize.training = False
    model = build_model(config, vec_normalize, seed=settings.seed)
    student = ResidualPolicyAgent(model, vec_normalize, config)
    env = make_env(config.env)
    rng = np.random.default_rng(settings.seed)
    steps = round(settings.episode_s / config.env.control_dt)
    observations: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    lines = [
        f"rounds={settings.rounds} episodes_per_gait={settings.episodes_per_gait} epochs={settings.epochs}"
    ]
    for round_ in range(settings.rounds):
        for g, gait in enumerate(gaits):
            teacher = teachers[gait]
            for episode in range(settings.episodes_per_gait):
                seed = settings.seed + 1000 * round_ + 100 * g + episode
                obs, _ = env.reset(seed=seed, options={"gait": gait})
                for _ in range(steps):
                    label = (
                        np.zeros(env.action_space.shape, np.float32)
                        if teacher is None
                        else teacher.predict(obs, deterministic=True)[0]
                    )
                    observations.append(obs)
                    labels.append(np.asarray(label, np.float32))
                    action = label if round_ == 0 else student.predict(obs, deterministic=True)[0]
                    obs, _, terminated, truncated, _ = env.step(action)
                    if terminated or truncated:
                        break
        x = np.asarray(observations)
        # the student's own normalisation, from every observation so far (frozen at the end)
        vec_normalize.obs_rms.mean = x.mean(axis=0).astype(np.float64)
        vec_normalize.obs_rms.var = x.var(axis=0).astype(np.float64)
        vec_normalize.obs_rms.count = float(len(x))
        loss = _fit(model, vec_normalize.normalize_obs(x), np.asarray(labels), settings, rng)
        line = f"round {round_ + 1}/{settings.rounds}: {len(x):,} samples, mse {loss:.5f}, {time.perf_counter() - started:.0f} s"
        lines.append(line)
        log(f"[{run_dir.name}] {line}")
    save_checkpoint(model, vec_normalize, checkpoint_dir(run_dir))  # step_000000000: it took no env steps
    (run_dir / DISTILL_FILE).write_text("\n".join(lines) + "\n")
    env.close()
    vec_normalize.close()
    return run_dir
