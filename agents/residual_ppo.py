"""Residual PPO on CPGQuad-v0: a thin layer over Stable-Baselines3's PPO.

The policy learns a residual on the hand-tuned CPG gait (``action_mode="residual"``), or the hip
targets themselves from scratch (``"direct"``). It starts at a near-zero residual: the action
head's weights are zeroed (mean action exactly 0) and its log std is small, so the first
rollouts are the hand-tuned gait plus a little exploration noise.

The wrapper stack, innermost first::

    CPGQuad-v0 -> [GaitSampler] -> EpisodeSpeed -> Monitor      (one per env)
    -> DummyVecEnv | SubprocVecEnv (env.vec_env) -> VecNormalize

A run folder ``<run_root>/<env>__<exp>_<gait>__<seed>__<YYYYmmdd-HHMMSS>/`` holds::

    config.yaml          resolved config (agents.config.load_config reads it back)
    command.txt          the command line of each session (one per line; resumes append)
    git_revision.txt     the git revision of each session ("unknown" outside git)
    progress.csv         timesteps, episode reward, forward speed, wall time per rollout
    tensorboard/         SB3's TensorBoard logs
    checkpoints/         latest.zip + latest_vecnormalize.pkl, and step_<n>.zip/.pkl pairs
"""

from __future__ import annotations

import math
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

import cpg_env  # noqa: F401  (registers CPGQuad-v0, also in subprocess workers)
from agents.callbacks import (
    CHECKPOINT_DIR,
    LATEST,
    SPEED_KEY,
    VECNORMALIZE_SUFFIX,
    CheckpointCallback,
    ProgressCallback,
    checkpoint_files,
    checkpoint_is_whole,
    load_vec_normalize,
    remove_orphan_temps,
    save_checkpoint,
    step_tag,
)
from agents.config import Config, ConfigError, EnvConfig, load_config, pin_gait_settings, to_yaml

ACTIVATIONS: dict[str, type[torch.nn.Module]] = {
    "tanh": torch.nn.Tanh,
    "relu": torch.nn.ReLU,
    "elu": torch.nn.ELU,
}
CONFIG_FILE = "config.yaml"
REPO_ROOT = Path(__file__).resolve().parent.parent


# --- environments ---------------------------------------------------------------------------


class GaitSampler(gym.Wrapper):
    """Draw each episode's gait uniformly from ``gaits`` at reset, from the env's own ``np_random``.

    A gait passed explicitly in ``reset(options={"gait": ...})`` wins over the draw.
    """

    def __init__(self, env: gym.Env, gaits: Sequence[str]) -> None:
        super().__init__(env)
        if not gaits:
            raise ValueError("GaitSampler needs at least one gait")
        self.gaits = tuple(gaits)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset on a gait drawn from ``np_random`` (seeded first when ``seed`` is given)."""
        options = dict(options or {})
        if options.get("gait") is None:
            if seed is not None:
                # The env seeds np_random inside reset(), after the gait must be known: reset once
                # to seed it, so that the draw below is reproducible from the seed.
                self.env.reset(seed=seed)
                seed = None
            options["gait"] = self.gaits[int(self.np_random.integers(len(self.gaits)))]
        return self.env.reset(seed=seed, options=options)


class EpisodeSpeed(gym.Wrapper):
    """Put the episode's mean forward speed (m/s) into the last step's ``info``, for Monitor."""

    def reset(self, **kwargs):
        """Reset and clear the running speed sum."""
        self._speed_sum, self._steps = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        """Step, accumulating ``info["x_velocity"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "x_velocity" in info:
            self._speed_sum += info["x_velocity"]
            self._steps += 1
        if terminated or truncated:
            info[SPEED_KEY] = self._speed_sum / self._steps if self._steps else 0.0
        return obs, reward, terminated, truncated, info


def make_env(env_cfg: EnvConfig, **env_overrides: Any) -> gym.Env:
    """One raw env as the config describes it (``env_overrides`` replace its keyword arguments).

    Multi-gait configs draw the gait at each reset, unless ``gait`` is given here.
    """
    env = gym.make(env_cfg.env_id, **(env_cfg.env_kwargs() | env_overrides))
    if env_cfg.multi_gait and "gait" not in env_overrides:
        env = GaitSampler(env, env_cfg.multi_gait)
    return env


def make_env_fn(env_cfg: EnvConfig, ignore_sigint: bool = False) -> Callable[[], gym.Env]:
    """A picklable factory of one monitored training env."""

    def factory() -> gym.Env:
        if ignore_sigint:
            # Ctrl-C reaches the whole process group; the workers must outlive it so that the
            # main process can save its final checkpoint and then close them cleanly.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        return Monitor(EpisodeSpeed(make_env(env_cfg)), info_keywords=(SPEED_KEY, "gait"))

    return factory


def make_vec_env(env_cfg: EnvConfig, n_envs: int | None = None, seed: int | None = 0) -> VecEnv:
    """``n_envs`` monitored envs (in processes as ``env_cfg.vec_env`` says), env i seeded with ``seed + i``."""
    n_envs = env_cfg.n_envs if n_envs is None else n_envs
    if env_cfg.vec_env == "subproc" or (env_cfg.vec_env == "auto" and n_envs > 1):
        venv: VecEnv = SubprocVecEnv([make_env_fn(env_cfg, ignore_sigint=True) for _ in range(n_envs)])
    else:
        venv = DummyVecEnv([make_env_fn(env_cfg) for _ in range(n_envs)])
    if seed is not None:
        venv.seed(seed)  # SB3 gives env i the seed seed + i at the next reset
    return venv


def normalize(venv: VecEnv, config: Config) -> VecNormalize:
    """Wrap ``venv`` in fresh VecNormalize statistics as the config asks."""
    return VecNormalize(
        venv,
        norm_obs=config.env.norm_obs,
        norm_reward=config.env.norm_reward,
        clip_obs=config.env.clip_obs,
        gamma=config.ppo.gamma,
    )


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
        # Ortho init (gain 0.01) leaves the mean a few hundredths off zero, which is a biased
        # residual on every step; zero weights still get gradients (dL/dW = g h^T), so it learns.
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
    return model


# --- run folders ----------------------------------------------------------------------------


def git_revision(repo: Path = REPO_ROOT) -> str:
    """``<sha>`` of HEAD, ``<sha>-dirty`` with uncommitted changes to tracked files, else "unknown"."""
    try:
        sha = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{sha}-dirty" if status else sha


def new_run_dir(config: Config, timestamp: str | None = None) -> Path:
    """Create ``<run_root>/<env>__<exp>_<gait>__<seed>__<timestamp>`` (suffixed if it exists)."""
    timestamp = timestamp or time.strftime("%Y%m%d-%H%M%S")
    base = Path(config.train.run_root) / config.run_name(timestamp)
    run_dir, n = base, 0
    while True:
        try:
            run_dir.mkdir(parents=True, exist_ok=False)
            return run_dir
        except FileExistsError:
            n += 1
            run_dir = base.with_name(f"{base.name}-{n}")


def record_session(run_dir: Path, config: Config, command: str) -> None:
    """Write the run's config.yaml and append the session's command line and git revision."""
    to_yaml(config, run_dir / CONFIG_FILE)
    with open(run_dir / "command.txt", "a") as file:
        file.write(command + "\n")
    with open(run_dir / "git_revision.txt", "a") as file:
        file.write(git_revision() + "\n")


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


def _newest_whole_checkpoint(run_dir: Path, config: Config) -> tuple[PPO, VecNormalize]:
    """The newest checkpoint of a run that loads and whose two files belong together: ``latest``,
    then the step checkpoints from the newest down. Says which one when it is not ``latest``."""
    checkpoint_dir = run_dir / CHECKPOINT_DIR
    steps = (
        sorted((p.stem for p in checkpoint_dir.glob("step_*.zip")), reverse=True)
        if checkpoint_dir.is_dir()
        else []
    )
    skipped: list[str] = []
    for tag in (LATEST, *steps):
        zip_path, vecnorm_path = checkpoint_files(checkpoint_dir, tag)
        if not (zip_path.is_file() and vecnorm_path.is_file()):
            skipped.append(f"{tag}: incomplete")
            continue
        try:
            vec_normalize = load_vec_normalize(vecnorm_path)
            vec_normalize.set_venv(make_vec_env(config.env, seed=None))
            # Passing the env to load() lets n_envs differ from the saved run's (buffers are rebuilt).
            model = PPO.load(zip_path, env=vec_normalize, device=config.ppo.device)
        except Exception as error:  # a truncated or corrupt file: SB3 and pickle raise many kinds
            skipped.append(f"{tag}: unreadable ({type(error).__name__}: {error})")
            continue
        if not checkpoint_is_whole(model, vec_normalize):
            skipped.append(f"{tag}: model and statistics from different saves")
            continue
        if skipped:
            print(
                f"[{run_dir.name}] resuming from {zip_path.name}, the newest intact checkpoint; skipped "
                + "; ".join(skipped)
            )
        return model, vec_normalize
    raise FileNotFoundError(
        f"no intact checkpoint to resume from in {checkpoint_dir}: " + ("; ".join(skipped) or "none saved")
    )


def checkpoint_paths(path: str | Path) -> tuple[Path, Path]:
    """(model zip, VecNormalize pickle) from a run folder, its checkpoints/ folder or a .zip."""
    path = Path(path)
    if path.is_dir():
        checkpoint_dir = path / CHECKPOINT_DIR if (path / CHECKPOINT_DIR).is_dir() else path
        zip_path, vecnorm_path = checkpoint_files(checkpoint_dir, LATEST)
    else:
        zip_path = path if path.suffix == ".zip" else path.with_name(path.name + ".zip")
        vecnorm_path = zip_path.with_name(zip_path.stem + VECNORMALIZE_SUFFIX)
    if not zip_path.is_file():
        raise FileNotFoundError(f"no checkpoint at {zip_path}")
    if not vecnorm_path.is_file():
        raise FileNotFoundError(f"checkpoint {zip_path} has no VecNormalize statistics at {vecnorm_path}")
    return zip_path, vecnorm_path


def _run_config_for(zip_path: Path) -> Config | None:
    """The config.yaml of the run a checkpoint belongs to, if there is one."""
    candidate = zip_path.parent.parent / CONFIG_FILE
    return load_config(candidate) if candidate.is_file() else None


# --- training -------------------------------------------------------------------------------


def train(
    config: Config | None = None,
    run_dir: str | Path | None = None,
    resume: str | Path | None = None,
    command: str | None = None,
) -> Path:
    """Train PPO as ``config`` says and return the run folder.

    ``resume``: a run folder to continue from its latest checkpoint, keeping ``num_timesteps``
    and the VecNormalize statistics, until ``config.train.total_timesteps`` (``config`` None
    takes the run's own config.yaml). Ctrl-C saves a final checkpoint, then re-raises
    ``KeyboardInterrupt``.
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
        run_dir = Path(run_dir) if run_dir is not None else new_run_dir(config)
        run_dir.mkdir(parents=True, exist_ok=True)
    checkpoint_dir = run_dir / CHECKPOINT_DIR
    orphans = remove_orphan_temps(checkpoint_dir)
    if orphans:
        print(f"[{run_dir.name}] removed {len(orphans)} temporary file(s) a killed save left behind")
    torch.set_num_threads(config.train.torch_threads)

    if resume is not None:
        model, vec_normalize = _newest_whole_checkpoint(run_dir, config)
        vec_normalize.training, vec_normalize.norm_reward = True, config.env.norm_reward
        # Fresh episodes for the resumed session, still reproducible from the checkpoint.
        seed = config.train.seed + model.num_timesteps
        model.set_random_seed(seed)
    else:
        seed = config.train.seed
        vec_normalize = normalize(make_vec_env(config.env, seed=seed), config)
        model = build_model(config, vec_normalize, seed=seed)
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
        configure(str(run_dir / "tensorboard"), ["tensorboard"])
        if config.train.tensorboard
        else Logger(None, [])
    )
    callbacks = [
        CheckpointCallback(checkpoint_dir, vec_normalize, config.train.checkpoint_every_steps),
        ProgressCallback(
            run_dir,
            config.train.total_timesteps,
            config.train.log_every_steps,
            config.train.progress_bar,
            label,
        ),
    ]
    print(
        f"[{label}] {'resuming at' if resume else 'starting at'} {start_steps:,} steps; training "
        f"{remaining:,} more with {config.env.n_envs} env(s)"
    )
    started = time.perf_counter()
    try:
        model.learn(remaining, callback=callbacks, reset_num_timesteps=resume is None, progress_bar=False)
    except KeyboardInterrupt:
        save_checkpoint(model, vec_normalize, checkpoint_dir, (LATEST, step_tag(model.num_timesteps)))
        print(
            f"\n[{label}] interrupted at {model.num_timesteps:,} steps; checkpoint saved. Resume with --resume {run_dir}"
        )
        raise
    else:
        save_checkpoint(model, vec_normalize, checkpoint_dir, (LATEST, step_tag(model.num_timesteps)))
        elapsed = time.perf_counter() - started
        sps = (model.num_timesteps - start_steps) / max(elapsed, 1e-9)
        print(
            f"[{label}] done: {model.num_timesteps:,} steps, {elapsed:.0f} s, {sps:,.0f} env steps/s -> {run_dir}"
        )
    finally:
        vec_normalize.close()
    return run_dir


# --- evaluation -----------------------------------------------------------------------------


def load_policy(path: str | Path, device: str = "cpu") -> tuple[PPO, VecNormalize]:
    """The model and its frozen VecNormalize statistics from a run folder or a checkpoint .zip."""
    zip_path, vecnorm_path = checkpoint_paths(path)
    model, vec_normalize = PPO.load(zip_path, device=device), load_vec_normalize(vecnorm_path)
    if not checkpoint_is_whole(model, vec_normalize):
        raise ValueError(
            f"{zip_path} ({model.num_timesteps} steps) and {vecnorm_path.name} "
            f"({vec_normalize.cpgquad_num_timesteps} steps) are from different saves (one was killed "
            "between its two renames); load a step checkpoint instead"
        )
    return model, vec_normalize


class ResidualPolicyAgent:
    """A trained policy that acts on raw env observations (it applies the saved normalisation).

    ``ResidualPolicyAgent.load("runs/<run>")`` (or a checkpoint .zip), then
    ``action, _ = agent.predict(obs)`` for an observation from a plain ``gym.make`` env.
    """

    def __init__(
        self, model: PPO, obs_normalizer: VecNormalize | None = None, config: Config | None = None
    ) -> None:
        self.model = model
        self.obs_normalizer = obs_normalizer
        if obs_normalizer is not None:
            obs_normalizer.training = False  # evaluation never moves the statistics
        self.config = config

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu") -> ResidualPolicyAgent:
        """Load from a run folder, its checkpoints/ folder, or a checkpoint .zip."""
        zip_path, _ = checkpoint_paths(path)
        model, vec_normalize = load_policy(path, device=device)
        return cls(model, vec_normalize, _run_config_for(zip_path))

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the policy saw it in training."""
        if self.obs_normalizer is None:
            return np.asarray(obs)
        return self.obs_normalizer.normalize_obs(np.asarray(obs))

    def predict(
        self,
        obs: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """(action, state) for one raw observation or a batch of them."""
        return self.model.predict(self.normalize_obs(obs), state, episode_start, deterministic)

    def make_env(self, **env_overrides: Any) -> gym.Env:
        """A raw env as in training (``env_overrides`` replace keyword arguments, e.g. ``gait``)."""
        if self.config is None:
            raise ValueError("this agent was loaded without its run's config.yaml; build the env yourself")
        return make_env(self.config.env, **env_overrides)


@dataclass(frozen=True)
class EpisodeSummary:
    """What one evaluation episode did."""

    total_reward: float
    """Sum of rewards."""
    steps: int
    """Control steps taken."""
    mean_x_velocity_m_s: float
    """Mean forward speed."""
    termination_reason: str | None
    """Why it ended early (None: time limit or max_steps)."""


def run_episode(
    env: gym.Env,
    agent: ResidualPolicyAgent | None = None,
    seed: int | None = None,
    max_steps: int | None = None,
    deterministic: bool = True,
    options: dict[str, Any] | None = None,
) -> EpisodeSummary:
    """Roll out one episode with ``agent`` (None: the zero action, i.e. the hand-tuned gait)."""
    obs, _ = env.reset(seed=seed, options=options)
    total, steps, speed_sum, reason = 0.0, 0, 0.0, None
    while max_steps is None or steps < max_steps:
        if agent is None:
            action = np.zeros(env.action_space.shape, dtype=np.float32)
        else:
            action, _ = agent.predict(obs, deterministic=deterministic)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        speed_sum += float(info.get("x_velocity", 0.0))
        if terminated or truncated:
            reason = info.get("termination_reason")
            break
    return EpisodeSummary(total, steps, speed_sum / steps if steps else math.nan, reason)


__all__ = [
    "EpisodeSpeed",
    "EpisodeSummary",
    "GaitSampler",
    "ResidualPolicyAgent",
    "build_model",
    "checkpoint_paths",
    "git_revision",
    "load_policy",
    "make_env",
    "make_env_fn",
    "make_vec_env",
    "new_run_dir",
    "normalize",
    "record_session",
    "run_episode",
    "train",
]
