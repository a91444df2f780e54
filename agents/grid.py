"""Training grids: train.py configurations (gaits × seeds × hyperparameter values) as Ray Tune trials.

A :class:`GridTrial` is one train.py run: a gait, a seed and dotted config overrides
(``ppo.learning_rate=1e-4``). :func:`run_grid` runs every trial of :func:`grid_trials` as a Tune
trial on a Ray cluster (a fresh local one, or ``address``); each trial calls
:func:`agents.residual_ppo.train` in its ordinary run folder,
``<run_root>/<grid name>/<env>__<exp>_<gait>__<seed>__<grid name>-<overrides>``. A trial whose
worker process (or node) dies is restarted by Tune (``max_failures``) and the restart resumes its
run folder from the newest whole checkpoint (agents/runs.py), so it loses at most
``train.checkpoint_every_steps`` of work; rerunning a killed grid with the same ``name`` resumes
every trial the same way. :func:`grid_markdown` is the summary table across trials
(scripts/train_grid.py prints it).
"""

from __future__ import annotations

import csv
import itertools
import math
import re
import signal
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from agents.config import Config, ConfigError, resolve_config, with_overrides
from agents.runs import COMMAND_FILE, PROGRESS_FILE, newest_checkpoint, step_checkpoints
from cpg_env.executor import import_ray
from cpg_env.reporting import MISSING, Column, column, formatted, from_row, markdown_table


@dataclass(frozen=True)
class GridTrial:
    """One train.py run of a grid: a gait, a seed and dotted overrides (``{"ppo.learning_rate": 1e-4}``)."""

    gait: str
    seed: int
    overrides: Mapping[str, Any] = field(default_factory=dict)

    @property
    def tag(self) -> str:
        """The overrides as a file-name part: ``learning_rate=0.0001`` (``default`` without any)."""
        parts = [f"{key.rsplit('.', 1)[-1]}={value}" for key, value in sorted(self.overrides.items())]
        return re.sub(r"[^A-Za-z0-9_.=\-]", "_", "_".join(parts)) or "default"

    @property
    def name(self) -> str:
        """``<gait>__seed<seed>__<tag>``, unique within a grid."""
        return f"{self.gait}__seed{self.seed}__{self.tag}"


def parse_sets(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["ppo.learning_rate=1e-4,3e-4", ...]`` -> ``{"ppo.learning_rate": [0.0001, 0.0003]}``
    (each value read as YAML: numbers, booleans, lists in brackets)."""
    sets: dict[str, list[Any]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key or "." not in key or not values.strip():
            raise ConfigError(
                f"--set wants SECTION.KEY=V1,V2,... (e.g. ppo.learning_rate=1e-4,3e-4), got {item!r}"
            )
        if key in sets:
            raise ConfigError(f"--set {key} given twice")
        sets[key] = [_yaml_value(v) for v in _split_values(values)]
    return sets


def _split_values(text: str) -> list[str]:
    """Split on commas outside brackets (``[64,64],[128,128]`` is two values)."""
    out, depth, current = [], 0, ""
    for char in text:
        depth += 1 if char in "[{" else -1 if char in "]}" else 0
        if char == "," and depth == 0:
            out.append(current)
            current = ""
        else:
            current += char
    return [*out, current]


def _yaml_value(text: str) -> Any:
    value = yaml.safe_load(text)
    # YAML 1.1 reads 1e-4 as a string (no dot): take it as the float it means
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def grid_trials(
    gaits: Sequence[str], seeds: Sequence[int], sets: Mapping[str, Sequence[Any]]
) -> list[GridTrial]:
    """Every (gait, seed, one value per ``sets`` key), gaits outermost."""
    if not gaits or not seeds:
        raise ConfigError("a grid needs at least one gait and one seed")
    keys = list(sets)
    combos = list(itertools.product(*(sets[k] for k in keys)))
    return [
        GridTrial(gait, int(seed), dict(zip(keys, combo, strict=True)))
        for gait in gaits
        for seed in seeds
        for combo in combos
    ]


def nested(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{"ppo.learning_rate": v}`` -> ``{"ppo": {"learning_rate": v}}`` (train.py's override form)."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = out
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def _merge(base: Mapping[str, Any], more: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in more.items():
        out[key] = (
            _merge(out[key], value)
            if isinstance(value, Mapping) and isinstance(out.get(key), Mapping)
            else value
        )
    return out


@dataclass(frozen=True)
class GridSpec:
    """What every trial of a grid shares: the name, the run root, the config file (train.py's
    layered YAML, e.g. agents/configs/ppo_residual.yaml) and extra overrides."""

    name: str
    run_root: str
    config_path: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """Nested overrides for every trial (e.g. ``{"train": {"total_timesteps": 100000}}``)."""

    @property
    def grid_root(self) -> Path:
        """The folder holding the grid's run folders."""
        return Path(self.run_root).resolve() / self.name


def trial_config(spec: GridSpec, trial: GridTrial) -> Config:
    """The trial's resolved config: the file for its gait, the grid's overrides, its seed and its values."""
    overrides = _merge(spec.overrides, {"train": {"seed": trial.seed, "run_root": str(spec.grid_root)}})
    config = resolve_config(spec.config_path, gait=trial.gait, overrides=overrides)
    return with_overrides(config, nested(trial.overrides)) if trial.overrides else config


def trial_run_dir(spec: GridSpec, trial: GridTrial, config: Config | None = None) -> Path:
    """The trial's run folder (fixed, so a restarted trial finds it)."""
    config = config or trial_config(spec, trial)
    return spec.grid_root / config.run_name(f"{spec.name}-{trial.tag}")


def run_trial(spec: GridSpec, trial: GridTrial) -> dict[str, Any]:
    """Train one trial in its run folder, resuming from its newest checkpoint if it has one; its summary row."""
    from agents.residual_ppo import train

    config = trial_config(spec, trial)
    run_dir = trial_run_dir(spec, trial, config)
    command = f"agents.grid trial {trial.name} of grid {spec.name}"
    if newest_checkpoint(run_dir) is not None:
        train(config, resume=run_dir, command=command + " (resumed)")
    else:
        train(config, run_dir=run_dir, command=command)
    return trial_row(trial, run_dir)


def trial_row(trial: GridTrial, run_dir: Path) -> dict[str, Any]:
    """A trial's figures from its run folder: env steps, sessions, and the last progress.csv line."""
    last: dict[str, str] = {}
    if (run_dir / PROGRESS_FILE).exists():
        with open(run_dir / PROGRESS_FILE, newline="") as file:
            for last in csv.DictReader(file):  # noqa: B007 (the last line is wanted)
                pass
    try:
        steps = step_checkpoints(run_dir)[-1][0]
    except FileNotFoundError:
        steps = 0
    sessions = (
        len((run_dir / COMMAND_FILE).read_text().splitlines()) if (run_dir / COMMAND_FILE).exists() else 0
    )

    def number(key: str) -> float:
        try:
            return float(last[key])
        except (KeyError, ValueError):
            return math.nan

    return {
        "trial": trial.name,
        "gait": trial.gait,
        "seed": trial.seed,
        "overrides": " ".join(f"{k}={v}" for k, v in sorted(trial.overrides.items())) or "-",
        "timesteps": steps,
        "sessions": sessions,
        "ep_reward_mean": number("ep_reward_mean"),
        "forward_speed_mean_m_s": number("forward_speed_mean_m_s"),
        "wall_time_s": number("wall_time_s"),
        "run_dir": str(run_dir),
    }


def _tune_trainable(params: dict[str, Any]) -> None:
    """The Tune function trainable: one trial (``params``: its ``spec`` and ``trial``)."""
    from ray import tune

    tune.report(run_trial(params["spec"], params["trial"]))


Trainable = Callable[[dict[str, Any]], None]


def run_grid(
    spec: GridSpec,
    trials: Sequence[GridTrial],
    *,
    address: str | None = None,
    cpus_per_trial: float | None = None,
    max_failures: int = 3,
    max_concurrent: int | None = None,
    trainable: Trainable | None = None,
) -> list[dict[str, Any]]:
    """Run ``trials`` as Tune trials and give one summary row per trial, in ``trials`` order.

    ``address``: a running Ray cluster (``"auto"``, ``host:6379``), None or ``"local"`` a fresh
    local one (shut down after). ``cpus_per_trial`` (None: the trials' largest ``env.n_envs``) is
    what Tune reserves for each trial. ``max_failures``: restarts of a trial whose worker died (each
    resumes from the newest checkpoint). ``trainable`` replaces :func:`_tune_trainable` (tests).
    """
    ray = import_ray()
    from ray import tune

    names = [t.name for t in trials]
    if len(set(names)) != len(names):
        raise ConfigError(f"grid trials must differ, got {names}")
    # a bad override fails here, before any cluster starts
    configs = [trial_config(spec, trial) for trial in trials]
    if cpus_per_trial is None:
        cpus_per_trial = float(max(c.env.n_envs for c in configs))
    owns = not ray.is_initialized()
    sigint = signal.getsignal(signal.SIGINT)  # Tune installs its own and leaves it
    if owns:
        local = address in (None, "local")
        ray.init(
            address="local" if local else address,
            logging_level="WARNING",
            **({"include_dashboard": False} if local else {}),
        )
    spec.grid_root.mkdir(parents=True, exist_ok=True)
    try:
        tuner = tune.Tuner(
            tune.with_resources(trainable or _tune_trainable, {"cpu": cpus_per_trial}),
            param_space={"spec": spec, "trial": tune.grid_search(list(trials))},
            tune_config=tune.TuneConfig(num_samples=1, max_concurrent_trials=max_concurrent),
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(spec.grid_root),
                failure_config=tune.FailureConfig(max_failures=max_failures),
                verbose=0,
            ),
        )
        results = tuner.fit()
    finally:
        signal.signal(signal.SIGINT, sigint)
        if owns:
            ray.shutdown()
    failed = {r.config["trial"].name: r.error for r in results if r.error is not None}
    rows = []
    for trial in trials:
        row = trial_row(trial, trial_run_dir(spec, trial))
        row["status"] = "error" if trial.name in failed else "done"
        row["error"] = str(failed.get(trial.name, ""))
        rows.append(row)
    return rows


GRID_COLUMNS: tuple[Column, ...] = (
    column("gait", "gait"),
    column("seed", "seed"),
    column("overrides", "overrides"),
    column("status", "status"),
    column("env steps", "timesteps"),
    column("sessions", "sessions"),
    Column("ep reward", formatted("ep_reward_mean", ".2f")),
    Column("speed (m/s)", formatted("forward_speed_mean_m_s", ".3f")),
    Column(
        "wall (s)", from_row(lambda r: MISSING if math.isnan(r["wall_time_s"]) else f"{r['wall_time_s']:.1f}")
    ),
    Column("run folder", from_row(lambda r: Path(r["run_dir"]).name)),
)
"""The grid's summary: one line per trial; ep reward and speed are the last logged rollout's
means (progress.csv), sessions the times the run was started or resumed."""


def grid_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The summary table across trials."""
    return markdown_table(rows, GRID_COLUMNS)


def default_name() -> str:
    """A grid name from the clock: ``grid-<YYYYmmdd-HHMMSS>``."""
    return time.strftime("grid-%Y%m%d-%H%M%S")


__all__ = [
    "GRID_COLUMNS",
    "GridSpec",
    "GridTrial",
    "default_name",
    "grid_markdown",
    "grid_trials",
    "nested",
    "parse_sets",
    "run_grid",
    "run_trial",
    "trial_config",
    "trial_row",
    "trial_run_dir",
]
