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
(scripts/train_grid.py prints it); a trial is "done" there only if it finished and trained.

Resources: each trial holds ``cpus_per_trial`` CPUs, by default its ``env.n_envs`` or, where no
node has that many, what the largest node has. A grid that asks for more than any node has fails
with :class:`GridResourcesError`, naming what it asked for and what the cluster has: at once on a
fresh local cluster, and after ``schedule_timeout_s`` with no trial able to start on a running one
(where an autoscaler may yet add a node that fits).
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

from agents.config import Config, ConfigError, resolve_config, with_overrides
from agents.runs import COMMAND_FILE, PROGRESS_FILE, newest_checkpoint, step_checkpoints
from cpg_env.batch.executor import import_ray
from cpg_env.batch.tables import MISSING, Column, column, formatted, from_row, markdown_table
from cpg_env.core.yaml_loader import YAMLFileError, parse_yaml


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
    """One ``--set`` value read as the project's YAML reads it (1e-4 is a float, as in YAML 1.2)."""
    try:
        return parse_yaml(text, repr(text), what="--set value")
    except YAMLFileError as error:
        raise ConfigError(str(error)) from error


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

DEFAULT_SCHEDULE_TIMEOUT_S = 30.0
"""How long a grid on a running cluster waits with no trial able to start, before it fails."""


class GridResourcesError(ConfigError):
    """The grid's trials ask for more than any node of the cluster has (the message names both)."""


def node_resources(ray: Any) -> list[dict[str, float]]:
    """The resources (``{"CPU": 2.0, ...}``) of each live node of the connected cluster."""
    return [dict(node["Resources"]) for node in ray.nodes() if node["Alive"]]


def _fits_a_node(asked: Mapping[str, float], nodes: Sequence[Mapping[str, float]]) -> bool:
    return any(all(node.get(key, 0.0) >= value for key, value in asked.items()) for node in nodes)


def _resources_error(
    asked: Mapping[str, float], nodes: Sequence[Mapping[str, float]], when: str
) -> GridResourcesError:
    cpus = [node.get("CPU", 0.0) for node in nodes]
    return GridResourcesError(
        f"each trial asks for {dict(asked)}, but no node of the cluster has that much{when}: "
        f"{len(nodes)} node(s) with {cpus} CPUs ({sum(cpus):g} in all). Ask for at most "
        f"{max(cpus, default=0.0):g} (cpus_per_trial, --cpus-per-trial) or add a node that has it"
    )


def default_cpus_per_trial(configs: Sequence[Config], nodes: Sequence[Mapping[str, float]]) -> float:
    """The trials' largest ``env.n_envs``, or the largest node's CPUs where that is fewer (a trial
    steps its envs in turn however many CPUs it holds; holding more than a node has never starts)."""
    wanted = float(max(c.env.n_envs for c in configs))
    largest = max((node.get("CPU", 0.0) for node in nodes), default=0.0)
    return min(wanted, largest) if largest > 0 else wanted


def _schedule_watchdog(ray: Any, asked: Mapping[str, float], timeout_s: float) -> Any:
    """A Tune callback that raises :class:`GridResourcesError` once trials have waited
    ``timeout_s`` with none running and their request fits no live node (Tune itself only warns,
    and waits for ever)."""
    from ray import tune
    from ray.tune.experiment import Trial

    class ScheduleWatchdog(tune.Callback):
        def __init__(self) -> None:
            self.waiting_since: float | None = None

        def on_step_begin(self, iteration: int, trials: list[Trial], **info: Any) -> None:
            statuses = {trial.status for trial in trials}
            if Trial.RUNNING in statuses or Trial.PENDING not in statuses:
                self.waiting_since = None
                return
            now = time.monotonic()
            if self.waiting_since is None:
                self.waiting_since = now
            elif now - self.waiting_since >= timeout_s:
                nodes = node_resources(ray)
                if not _fits_a_node(asked, nodes):
                    raise _resources_error(asked, nodes, f" (no trial could start in {timeout_s:g} s)")
                self.waiting_since = now  # it fits now (a node joined): the cluster is only busy

    return ScheduleWatchdog()


def trial_status(row: Mapping[str, Any], error: object | None) -> str:
    """A trial's summary status: "error" (its last attempt failed), "not trained" (it ended
    without a step checkpoint, or never started) or "done"."""
    if error is not None:
        return "error"
    return "done" if row["timesteps"] > 0 else "not trained"


def _check_grid_args(
    cpus_per_trial: float | None, max_failures: int, max_concurrent: int | None, schedule_timeout_s: float
) -> None:
    """Refuse settings :func:`run_grid` cannot run with, naming the bad value."""
    problems = [
        ("cpus_per_trial", cpus_per_trial, cpus_per_trial is None or cpus_per_trial > 0, "> 0"),
        ("max_failures", max_failures, max_failures >= 0, ">= 0"),
        ("max_concurrent", max_concurrent, max_concurrent is None or max_concurrent >= 1, ">= 1"),
        ("schedule_timeout_s", schedule_timeout_s, schedule_timeout_s > 0, "> 0"),
    ]
    for name, value, ok, valid in problems:
        if not ok:
            raise ConfigError(f"{name} must be {valid}, got {value!r}")


def run_grid(
    spec: GridSpec,
    trials: Sequence[GridTrial],
    *,
    address: str | None = None,
    cpus_per_trial: float | None = None,
    max_failures: int = 3,
    max_concurrent: int | None = None,
    schedule_timeout_s: float = DEFAULT_SCHEDULE_TIMEOUT_S,
    trainable: Trainable | None = None,
) -> list[dict[str, Any]]:
    """Run ``trials`` as Tune trials and give one summary row per trial, in ``trials`` order.

    ``address``: a running Ray cluster (``"auto"``, ``host:6379``), None or ``"local"`` a fresh
    local one (shut down after). ``cpus_per_trial`` (None: :func:`default_cpus_per_trial`) is
    what Tune reserves for each trial; more than any node has is a :class:`GridResourcesError`,
    at once on a fresh local cluster, after ``schedule_timeout_s`` without a trial able to start
    on a running one. ``max_failures``: restarts of a trial whose worker died (each resumes from
    the newest checkpoint). ``trainable`` replaces :func:`_tune_trainable` (tests).
    """
    names = [t.name for t in trials]
    if len(set(names)) != len(names):
        raise ConfigError(f"grid trials must differ, got {names}")
    _check_grid_args(cpus_per_trial, max_failures, max_concurrent, schedule_timeout_s)
    # a bad override fails here, before Ray is even imported
    configs = [trial_config(spec, trial) for trial in trials]
    ray = import_ray()
    from ray import tune

    owns = not ray.is_initialized()
    local = owns and address in (None, "local")
    sigint = signal.getsignal(signal.SIGINT)  # Tune installs its own and leaves it
    if owns:
        ray.init(
            address="local" if local else address,
            logging_level="WARNING",
            **({"include_dashboard": False} if local else {}),
        )
    try:
        nodes = node_resources(ray)
        if cpus_per_trial is None:
            cpus_per_trial = default_cpus_per_trial(configs, nodes)
        asked = {"CPU": float(cpus_per_trial)}
        if local and not _fits_a_node(asked, nodes):
            raise _resources_error(asked, nodes, "")  # a fresh local cluster never grows
        spec.grid_root.mkdir(parents=True, exist_ok=True)
        tuner = tune.Tuner(
            tune.with_resources(trainable or _tune_trainable, {"cpu": cpus_per_trial}),
            param_space={"spec": spec, "trial": tune.grid_search(list(trials))},
            tune_config=tune.TuneConfig(num_samples=1, max_concurrent_trials=max_concurrent),
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(spec.grid_root),
                failure_config=tune.FailureConfig(max_failures=max_failures),
                callbacks=[_schedule_watchdog(ray, asked, schedule_timeout_s)],
                verbose=0,
            ),
        )
        results = tuner.fit()
    finally:
        signal.signal(signal.SIGINT, sigint)
        if owns:
            ray.shutdown()
    errors = {r.config["trial"].name: r.error for r in results}
    rows = []
    for trial in trials:
        row = trial_row(trial, trial_run_dir(spec, trial))
        error = errors.get(trial.name)
        row["status"] = trial_status(row, error)
        row["error"] = "" if error is None else str(error)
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
    "DEFAULT_SCHEDULE_TIMEOUT_S",
    "GRID_COLUMNS",
    "GridResourcesError",
    "GridSpec",
    "GridTrial",
    "default_cpus_per_trial",
    "default_name",
    "grid_markdown",
    "grid_trials",
    "nested",
    "node_resources",
    "parse_sets",
    "run_grid",
    "run_trial",
    "trial_config",
    "trial_row",
    "trial_run_dir",
    "trial_status",
]
