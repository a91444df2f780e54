"""Residual PPO on CPGQuad-v0: a thin layer over Stable-Baselines3's PPO.

The policy learns a residual on the hand-tuned CPG gait (``action_mode="residual"``), or the hip
targets themselves from scratch (``"direct"``). It starts at a near-zero residual: the action
head's weights are zeroed (mean action exactly 0) and its log std is small, so the first
rollouts are the hand-tuned gait plus a little exploration noise.

The envs it trains on, and their wrapper stack, are agents/envs.py's; the trained policy as a
user holds it is :class:`agents.agent.ResidualPolicyAgent`. A run's folder, its checkpoints and the loader of trained policies are agents/runs.py's.
"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from agents.agent import ResidualPolicyAgent
from agents.callbacks import CheckpointCallback, EvalCallback, ProgressCallback, StopOnRequest, StopRequest
from agents.config import Config, ConfigError, load_config, pin_gait_settings
from agents.curriculum import TerrainCurriculumCallback
from agents.envs import Float32RewardSubprocVecEnv, make_env, make_env_fn, make_vec_env, normalize
from agents.policy import zero_action_head
from agents.runs import (
    CONFIG_FILE,
    TENSORBOARD_DIR,
    checkpoint_dir,
    new_run_dir,
    newest_checkpoint,
    record_session,
    remove_orphan_temps,
    resume_checkpoint,
    save_checkpoint,
    sigint_deferred,
)
from agents.warm_start import init_checkpoint, warm_start
from agents.wrappers import EpisodeSpeed, GaitSampler

ACTIVATIONS: dict[str, type[torch.nn.Module]] = {
    "tanh": torch.nn.Tanh,
    "relu": torch.nn.ReLU,
    "elu": torch.nn.ELU,
}


# --- the model ------------------------------------------------------------------------------


def build_model(config: Config, env: VecEnv, seed: int | None = None) -> PPO:
    """A fresh PPO whose initial policy mean is the zero residual (if ``zero_init_action_mean``)."""
    p = config.ppo
    policy_kwargs = {
        "net_arch": {"pi": list(p.net_arch), "vf": list(p.net_arch)},
        "activation_fn": ACTIVATIONS[p.activation],
        "log_std_init": p.log_std_init,
        "ortho_init": p.ortho_init,
    }
    model = PPO(
        "MlpPolicy",
        env,
        learning_rate=LinearSchedule(p.learning_rate, 0.0, 1.0) if p.anneal_lr else p.learning_rate,
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm,
        target_kl=p.target_kl,
        stats_window_size=config.train.stats_window_episodes,
        policy_kwargs=policy_kwargs,
        seed=seed,
        device=p.device,
        verbose=0,
    )
    if p.zero_init_action_mean:
        zero_action_head(model.policy)
    return model


# --- run folders ----------------------------------------------------------------------------


def _check_resumable(saved: Config, config: Config) -> None:
    """A resumed run may change its budget and logging, not its env or algorithm."""
    saved_d, new_d = saved.to_dict(), config.to_dict()
    for section in ("env", "ppo"):
        for key, value in new_d[section].items():
            if key not in ("n_envs", "vec_env") and saved_d[section][key] != value:
                raise ConfigError(
                    f"cannot resume with {section}.{key}={value!r}: the run was trained with "
                    f"{saved_d[section][key]!r}; start a new run instead"
                )
    if saved.train.seed != config.train.seed or saved.train.exp_name != config.train.exp_name:
        raise ConfigError("cannot resume with another train.seed or train.exp_name: they name the run")


# --- training -------------------------------------------------------------------------------


def train(
    config: Config | None = None,
    run_dir: str | Path | None = None,
    resume: str | Path | None = None,
    command: str | None = None,
    exit_after_ctrl_c: bool = False,
) -> Path:
    """Train PPO as ``config`` says and return the run folder.

    ``resume``: a run folder to continue from its latest checkpoint, keeping ``num_timesteps``
    and the VecNormalize statistics, until ``config.train.total_timesteps`` (``config`` None
    takes the run's own config.yaml; the newest intact checkpoint is taken, and a skipped newer
    one named).

    ``config.eval`` evaluates the policy deterministically at the session's first step and every
    ``eval.every_steps`` steps, and keeps the best checkpoint in ``best/``
    (:class:`agents.callbacks.EvalCallback`, the rule in :class:`agents.config_schema.EvalConfig`).

    Ctrl-C asks the run to stop at the next env step; it then saves a final checkpoint, says
    so and raises ``KeyboardInterrupt``. A second Ctrl-C, whenever it comes, aborts: it
    abandons that save (or skips it, if the save had not begun: the model may be mid-update),
    names the last whole checkpoint and raises. No file is torn by either: each checkpoint file,
    progress.csv row and message is written whole before a Ctrl-C lands.
    ``exit_after_ctrl_c``: the caller exits once a Ctrl-C stopped the run (train.py's main), so
    Ctrl-C is left ignored then (:class:`agents.callbacks.StopRequest`).
    """
    command = command or shlex.join([Path(sys.executable).name, *sys.argv])
    if resume is not None:
        run_dir = Path(resume)
        saved = load_config(run_dir / CONFIG_FILE)
        config = saved if config is None else pin_gait_settings(config)
        _check_resumable(saved, config)
    elif config is None:
        raise ValueError("train() needs a config, or resume= a run folder")
    else:
        config = pin_gait_settings(config)
        source = init_checkpoint(config)  # a bad train.init_from fails here, before a run folder is made
        run_dir = Path(run_dir) if run_dir is not None else new_run_dir(config)
        run_dir.mkdir(parents=True, exist_ok=True)
    checkpoints = checkpoint_dir(run_dir)
    orphans = remove_orphan_temps(checkpoints)
    if orphans:
        print(f"[{run_dir.name}] removed {len(orphans)} temporary checkpoint(s) a killed save left behind")
    torch.set_num_threads(config.train.torch_threads)

    if resume is not None:
        model, vec_normalize, _ = resume_checkpoint(
            run_dir, lambda: make_vec_env(config.env, seed=None), device=config.ppo.device
        )
        vec_normalize.training, vec_normalize.norm_reward = True, config.env.norm_reward
        # Fresh episodes for the resumed session, still reproducible from the checkpoint.
        seed = config.train.seed + model.num_timesteps
        model.set_random_seed(seed)
    else:
        seed = config.train.seed
        vec_normalize = normalize(make_vec_env(config.env, seed=seed), config)
        model = build_model(config, vec_normalize, seed=seed)
        if source is not None:
            warm_start(model, vec_normalize, source)
            print(f"[{run_dir.name}] starting from the policy of {source}")
    # only once the run is known to go on: a resume that failed leaves its folder as it was
    record_session(run_dir, config, command)

    start_steps = model.num_timesteps
    remaining = config.train.total_timesteps - start_steps
    label = run_dir.name
    if remaining <= 0:
        print(
            f"[{label}] already at {start_steps:,} of {config.train.total_timesteps:,} steps; nothing to train"
        )
        vec_normalize.close()
        return run_dir

    model.set_logger(
        configure(str(run_dir / TENSORBOARD_DIR), ["tensorboard"])
        if config.train.tensorboard
        else Logger(None, [])
    )
    stop = StopRequest(label, ignore_after_stop=exit_after_ctrl_c)
    callbacks = [
        CheckpointCallback(checkpoints, vec_normalize, config.train.checkpoint_every_steps),
        ProgressCallback(
            run_dir,
            config.train.total_timesteps,
            config.train.log_every_steps,
            config.train.progress_bar,
            label,
        ),
        StopOnRequest(stop),
    ]
    if config.eval.enabled:
        callbacks.insert(1, EvalCallback(run_dir, config, vec_normalize, label, stop))
    if config.env.terrain_curriculum:
        callbacks.append(TerrainCurriculumCallback())
    print(
        f"[{label}] {'resuming at' if resume else 'starting at'} {start_steps:,} steps; training "
        f"{remaining:,} more with {config.env.n_envs} env(s)"
    )
    started = time.perf_counter()
    # Ctrl-C stays with the stop request until train() is done: through the final save, its
    # message and the envs' closing, so that a second press is an abort wherever it lands.
    with stop.handling_sigint():
        try:
            interrupted = False
            try:
                model.learn(
                    remaining, callback=callbacks, reset_num_timesteps=resume is None, progress_bar=False
                )
            except KeyboardInterrupt:  # a second Ctrl-C before the stop landed, or raised by code
                interrupted = True
            if stop.aborted:
                _say_abandoned(model, run_dir, "before the final save")
                raise KeyboardInterrupt
            saved = _final_save(model, vec_normalize, run_dir)
            if interrupted or stop.requested:  # (a first Ctrl-C during the final save lets it finish)
                with sigint_deferred():
                    print(
                        f"\n[{label}] interrupted at {model.num_timesteps:,} steps; checkpoint {saved.name} "
                        f"saved. Resume with --resume {run_dir}",
                        flush=True,
                    )
                raise KeyboardInterrupt
            elapsed = time.perf_counter() - started
            sps = (model.num_timesteps - start_steps) / max(elapsed, 1e-9)
            print(
                f"[{label}] done: {model.num_timesteps:,} steps, {elapsed:.0f} s, {sps:,.0f} env steps/s -> {run_dir}"
            )
        finally:
            vec_normalize.close()
    return run_dir


def _say_abandoned(model: PPO, run_dir: Path, when: str) -> None:
    """Name the last whole checkpoint after a second Ctrl-C (``when``: where it came)."""
    with sigint_deferred():  # a further press must not cut the message short
        last = newest_checkpoint(run_dir)
        print(
            f"\n[{run_dir.name}] interrupted again {when} at {model.num_timesteps:,} steps; "
            + (
                f"the last whole checkpoint is {last.name}. Resume with --resume {run_dir}"
                if last is not None
                else "no whole checkpoint was saved"
            ),
            flush=True,
        )


def _final_save(model: PPO, vec_normalize: VecNormalize, run_dir: Path) -> Path:
    """Save the session's last checkpoint; a Ctrl-C that abandons it names the last whole one and re-raises."""
    try:
        return save_checkpoint(model, vec_normalize, checkpoint_dir(run_dir))
    except KeyboardInterrupt:
        _say_abandoned(model, run_dir, "during the final save")
        raise


__all__ = [
    "EpisodeSpeed",
    "Float32RewardSubprocVecEnv",
    "GaitSampler",
    "ResidualPolicyAgent",
    "build_model",
    "make_env",
    "make_env_fn",
    "make_vec_env",
    "normalize",
    "train",
]
