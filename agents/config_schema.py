"""The typed sections of a residual-PPO run config (env, ppo, train, eval) and the whole :class:`Config`,
as frozen dataclasses that check themselves."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from agents.config_checks import ConfigError, _build, _check, _check_types, _plain
from cpg_env import registered_ids
from cpg_env.core.env_config import CPGQuadConfig
from cpg_env.core.gaits import gait_names

_ENV_SETTINGS = frozenset(f.name for f in dataclasses.fields(CPGQuadConfig))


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

    One env step takes ~0.2 ms, less than a SubprocVecEnv round trip, so on few cores ``dummy``
    is faster than ``subproc`` (2 cores: 1,400 vs 710 env steps/s with 2 envs), and ``native``
    faster than both (2 cores, residual PPO on trot: 4,499 env steps/s with 32 envs against 1,797
    for 4 in ``dummy``; docs/results/speed.md). The choice is one of speed only:
    both hand the policy float32 rewards (agents.residual_ppo.Float32RewardSubprocVecEnv), so the
    same seed trains the same weights, bit for bit, with either (tested)."""
    norm_obs: bool = True
    """Normalise observations with running statistics (VecNormalize)."""
    norm_reward: bool = True
    """Scale rewards by the running std of the discounted return (VecNormalize)."""
    clip_obs: float = 10.0
    """Clip normalised observations to +-clip_obs."""
    terrain_curriculum: bool = False
    """Draw each episode's ground at reset (:class:`agents.curriculum.TerrainCurriculum`), each env
    climbing to harder ground while its robot keeps its feet; needs ``terrain`` set (its grid)."""

    def __post_init__(self) -> None:
        own = [f for f in dataclasses.fields(self) if f.name == "gait" or f.name not in _ENV_SETTINGS]
        _check_types(self, own, "env")  # the env's own settings are checked by CPGQuadConfig
        known = gait_names()
        for name in (self.gait, *self.multi_gait):
            if name not in known:
                raise ConfigError(f"env: unknown gait {name!r}; valid gaits are {list(known)}")
        if self.terrain_curriculum and self.terrain is None:
            raise ConfigError(
                "env.terrain_curriculum needs env.terrain (e.g. {kind: flat}): the heightfield grid whose "
                "ground each episode the curriculum draws"
            )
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
    variant: Literal["flat", "robust"] = "flat"
    """What the run trains: ``flat`` (the perfect world) or ``robust`` (the config file's ``robust``
    layer: pushes, a randomised body and the terrain curriculum); ``install_pretrained`` files it
    under that variant."""
    init_from: str | None = None
    """Start from this policy's weights and VecNormalize statistics instead of a fresh policy
    (fine-tuning; the run still counts its steps from 0): a run folder, a checkpoint folder, or
    ``"pretrained"`` for the shipped flat policy of the run's gait. A resumed run ignores it."""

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
        _check(
            "train.init_from",
            self.init_from is None or self.init_from.strip() != "",
            "must be a run or checkpoint folder, 'pretrained', or null",
            self.init_from,
        )
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", self.exp_name):
            raise ConfigError(
                f"train.exp_name must be letters, digits, '_', '-' or '.', got {self.exp_name!r}"
            )


@dataclass(frozen=True)
class EvalConfig:
    """Periodic deterministic evaluation during training, SB3's ``EvalCallback`` pattern
    (:class:`agents.callbacks.EvalCallback`), and the best checkpoint it keeps.

    At a session's first step (step 0 of a new run) and then every ``every_steps`` env steps, the
    policy as it stands acts deterministically on each of the training's gaits (``env.gait``, or
    every gait of ``env.multi_gait``) for one full episode per seed, in the training's env
    settings, its observations normalised by the training statistics frozen (VecNormalize with
    ``training=False, norm_reward=False``). Each evaluation logs ``eval/speed_m_s`` (mean forward
    speed), ``eval/falls`` (episodes that fell), ``eval/footfall_fidelity`` (the share of episodes
    whose feet were entrained on the gait table, :func:`cpg_env.lab.metrics.footfall_fidelity`'s
    verdict), ``eval/legs_entrained`` (mean of 4), ``eval/gait_kept`` (the share that kept the
    gait) and ``eval/return`` (mean episode return, unnormalised) to SB3's logger (TensorBoard), at
    the evaluation's step, and one row to the run's ``evaluations.csv``.

    **The best checkpoint** (``best/`` in the run folder: model.zip, vecnormalize.pkl and
    evaluation.yaml, the evaluation that chose it) is the evaluation with the highest mean speed
    among those in which *no episode fell and every episode kept its gait*
    (:func:`cpg_env.lab.benchmark.gait_kept`: entrained on the table, upright, every duty at least the
    gait's ``min_duty``); with ``env.action_mode: direct``, which runs no CPG to be entrained on,
    among those in which no episode fell. A later evaluation must be strictly faster to replace
    it. A resumed run keeps its ``best/`` and compares against it.
    """

    every_steps: int = 100_000
    """Evaluate every this many env steps (at the first rollout to reach each multiple, as
    checkpoints are saved: with ``train.checkpoint_every_steps`` the same, every checkpoint has
    its evaluation); 0 never evaluates, and keeps no ``best/``."""
    seeds: tuple[int, ...] = (200, 201, 202)
    """Reset seeds of the evaluation episodes, one episode per seed and gait. They must differ from
    the training envs' seeds (``train.seed + i``, i < ``env.n_envs``); the defaults also differ from
    ``cpgquad evaluate``'s (100-109), so that picking the best checkpoint on them leaves the final
    comparison's episodes unseen."""

    def __post_init__(self) -> None:
        _check_types(self, dataclasses.fields(self), "eval")
        _check("eval.every_steps", self.every_steps >= 0, "must be >= 0 (0: no evaluation)", self.every_steps)
        if self.every_steps > 0:
            _check("eval.seeds", len(self.seeds) >= 1, "must name at least one seed", list(self.seeds))
        bad = [s for s in self.seeds if not 0 <= s < 2**32]
        _check(
            "eval.seeds", not bad, f"must be in [0, 2**32) (numpy's seeds); {bad} are not", list(self.seeds)
        )
        repeated = sorted({s for s in self.seeds if self.seeds.count(s) > 1})
        _check(
            "eval.seeds",
            not repeated,
            f"must differ (deterministic episodes repeat); {repeated} repeat",
            list(self.seeds),
        )

    @property
    def enabled(self) -> bool:
        """Whether the run evaluates at all."""
        return self.every_steps > 0


@dataclass(frozen=True)
class Config:
    """A resolved run configuration."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """The environment."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """The algorithm."""
    train: TrainConfig = field(default_factory=TrainConfig)
    """The run."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """The periodic evaluation and the best checkpoint."""

    def __post_init__(self) -> None:
        last_seed = self.train.seed + self.env.n_envs - 1  # env i is seeded with seed + i
        _check(
            "train.seed",
            last_seed < 2**32,
            f"+ env.n_envs - 1 = {last_seed} must be < 2**32",
            self.train.seed,
        )
        training = range(self.train.seed, self.train.seed + self.env.n_envs)
        shared = sorted(s for s in set(self.eval.seeds) if s in training)
        if shared and self.eval.enabled:
            raise ConfigError(
                f"eval.seeds {shared} are training env seeds (train.seed + i for i < env.n_envs: "
                f"{training.start}..{training.stop - 1}); evaluate on seeds the policy did not train on"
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
