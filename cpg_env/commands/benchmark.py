"""Benchmark every gait with the procedural sine gait, the hand-tuned CPG and any PPO policies
(``cpgquad benchmark``, ``python -m cpg_env benchmark``, or scripts/benchmark_gaits.py in a checkout).

    cpgquad benchmark                        # quick: 2 seeds, 8 s episodes
    cpgquad benchmark --full                 # acceptance: 5 fresh seeds, 20 s
    cpgquad benchmark --transitions --video --rerun results/benchmark.rrd
    cpgquad benchmark --ppo runs/<run> runs/<other run>
    cpgquad benchmark --pretrained           # + shipped policies
    cpgquad benchmark --full --feedback      # + the phase-resetting CPG

Writes into ``--out`` (default ``results/``): ``benchmark.csv`` (one row per episode),
``benchmark.md`` (mean ± std per gait and agent), ``gait_<gait>.png`` (footfall diagrams),
``speed.png``, ``cost_of_transport.png``. ``benchmark.md`` ends with the acceptance: per agent,
the gaits entrained (every foot once per CPG cycle at the table's lag) on >= 80 % of their seeds,
and which of those run at >= 0.3 m/s without a fall. ``--full`` runs seeds 2000-2004, which neither
the tuner's search (0, 1, ...) nor its validation (1000, ...) has seen; with ``--transitions`` also
``transitions.csv``, ``transitions_<plan>.png`` and a section of ``benchmark.md`` (the two
schedules of :data:`cpg_env.lab.transitions.SHIPPED_PLANS`); with ``--video``
``video_<gait>.mp4`` (the hand-tuned CPG, first seed); with ``--rerun FILE.rrd`` a Rerun recording
of every first-seed episode. ``--pretrained [GAIT ...]`` adds the residual policies shipped in
agents/pretrained/ (all, or the gaits named) as the agent ``pretrained``, each on its own gait only.

Trained agents come from other packages: each entry point of the group ``cpgquad.benchmark_agents``
(an :class:`AgentSource`, such as ``agents``' ``--ppo`` and ``--pretrained``) adds its flags and its
agents, so this module never imports them.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

from cpg_env.batch.executor import add_executor_arguments, executor_from_args
from cpg_env.batch.tables import markdown_table, write_csv
from cpg_env.cli import registered
from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S
from cpg_env.core.extras import require_installed
from cpg_env.core.gaits import gait_names
from cpg_env.lab.baselines import CPGBaseline, SineBaseline
from cpg_env.lab.benchmark import (
    BENCHMARK_COLUMNS,
    BenchmarkResult,
    acceptance_markdown,
    gait_acceptance,
    run_benchmark,
)
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.lab.rollout import Agent, NamedAgent, default_warmup_s
from cpg_env.lab.transitions import (
    SHIPPED_PLANS,
    transitions_over_seeds,
    transitions_summary,
    transitions_summary_markdown,
)
from cpg_env.viz.plots import cost_of_transport_bars, gait_diagram, save_figure, speed_bars, transition_figure
from cpg_env.viz.video import record_video

QUICK_SEEDS, QUICK_EPISODE_S, QUICK_FIRST_SEED = 2, 8.0, 0
FULL_SEEDS, FULL_EPISODE_S, FULL_FIRST_SEED = 5, 20.0, 2000
AGENT_SOURCE_GROUP = "cpgquad.benchmark_agents"
FEEDBACK_CPG = "cpg_reset"
"""The agent (and generator) name of the CPG with phase resetting at LF touchdown."""
RAMPED_CPG = "cpg_ramp"
RAMP_CYCLES = 0.5
"""The transitions' ramped CPG: lags, mapping and frequency moved over half a cycle. Picked on the
two shipped plans, 4 switches each run: on seeds 100-119 at the plans' times, and on seeds 200-203
with the switches moved by 0, 0.1, ..., 0.4 s. Of 0.5, 0.75, 1, 1.5 and 2 cycles only 0.5 never
fell in either set; it was entrained within 3 cycles after 59 of the 80 switches at the plans'
times (0.75: 58, the sine table: 51) and 45 of 80 with them moved (0.75: 47, the sine table: 34)."""
# the mode fills in what the flags leave out, so the shared flags have no defaults of their own here
FLAGS = EpisodeFlags(seeds=None, first_seed=None, episode_s=None, out=Path("results"))


class AgentSource(Protocol):
    """Trained agents a package adds to the benchmark (an entry point of ``cpgquad.benchmark_agents``)."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare the flags that choose the agents."""

    def agents(self, args: argparse.Namespace) -> tuple[list[Agent], dict[str, Agent]]:
        """The agents the parsed flags ask for: those run on every gait, and gait -> an agent that
        runs on that gait only; ``SystemExit`` naming the flag where one cannot be loaded."""


def agent_sources() -> list[AgentSource]:
    """The installed packages' agent sources, by entry-point name (one that fails to import is
    named on stderr and left out: the benchmark of the baselines needs none of them)."""
    sources = []
    for name, entry in registered(AGENT_SOURCE_GROUP).items():
        try:
            sources.append(entry.load())
        except ImportError as err:
            print(f"benchmark: agent source {name!r} ({entry.target}) left out: {err}", file=sys.stderr)
    return sources


def parse_args(
    argv: Sequence[str] | None, sources: Sequence[AgentSource] | None = None
) -> argparse.Namespace:
    """The command line (the sources' flags included)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="2 seeds, 8 s episodes (the default)")
    mode.add_argument(
        "--full", action="store_true", help="the acceptance run: 5 fresh seeds (2000-2004), 20 s"
    )
    p.add_argument(
        "--gaits", nargs="+", choices=gait_names(), default=list(gait_names()), help="gaits to run"
    )
    FLAGS.add_to(
        p,
        seeds="seeds per gait and agent (overrides the mode)",
        first_seed="the first of the seeds (overrides the mode)",
        episode_s="episode length in simulated seconds (overrides the mode)",
    )
    p.add_argument(
        "--warmup-s", type=float, help="start-up left out of gait statistics (default: min(2, length/4))"
    )
    p.add_argument(
        "--contact-debounce-s",
        type=float,
        default=DEFAULT_CONTACT_DEBOUNCE_S,
        help="contact/no-contact runs this short count as chatter (0: raw touch sensors)",
    )
    for source in agent_sources() if sources is None else sources:
        source.add_arguments(p)
    p.add_argument(
        "--video",
        action="store_true",
        help="an mp4 per gait (hand-tuned CPG, first seed): the robot beside a live footfall diagram",
    )
    p.add_argument("--rerun", type=Path, metavar="FILE.rrd", help="log first-seed episodes to a Rerun file")
    p.add_argument("--transitions", action="store_true", help="compare generators through a gait schedule")
    p.add_argument(
        "--feedback",
        action="store_true",
        help="add the CPG with phase resetting at LF touchdown (generator cpg_reset) as the agent cpg_reset",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    add_executor_arguments(p)  # --workers N, --ray [ADDRESS]: where the episodes run
    args = p.parse_args(argv)
    if args.seeds is None:
        args.seeds = FULL_SEEDS if args.full else QUICK_SEEDS
    if args.episode_s is None:
        args.episode_s = FULL_EPISODE_S if args.full else QUICK_EPISODE_S
    if args.first_seed is None:
        args.first_seed = FULL_FIRST_SEED if args.full else QUICK_FIRST_SEED
    FLAGS.check(p, args)
    args.warmup_s = args.warmup_s if args.warmup_s is not None else default_warmup_s(args.episode_s)
    return args


class _NoBar:
    """What the loops below use of a tqdm bar, for a base install without tqdm (the ``rl`` extra
    brings it): the benchmark runs the same, without a progress bar."""

    def __init__(self, iterable=None, **_: object) -> None:
        self._iterable = iterable

    def __iter__(self):
        return iter(self._iterable)

    def __enter__(self) -> _NoBar:
        return self

    def __exit__(self, *_: object) -> None:
        return None

    def update(self, n: int = 1) -> None:
        """Nothing to draw."""

    def set_postfix_str(self, text: str) -> None:
        """Nothing to draw."""


def _progress_bar() -> type:
    """tqdm where it is installed, else a bar that draws nothing."""
    try:
        from tqdm import tqdm
    except ModuleNotFoundError:
        return _NoBar
    return tqdm


def merge_results(first: BenchmarkResult, more: Sequence[BenchmarkResult]) -> BenchmarkResult:
    """One benchmark from several, rows grouped by gait in ``first``'s gait order."""
    rows = [row for result in (first, *more) for row in result.rows]
    order = {gait: i for i, gait in enumerate(first.gaits)}
    episodes = dict(first.episodes)
    agents = list(first.agents)
    for result in more:
        episodes |= result.episodes
        agents += [name for name in result.agents if name not in agents]
    return BenchmarkResult(
        rows=sorted(rows, key=lambda row: order[row["gait"]]),  # stable: agent order kept per gait
        episodes=episodes,
        agents=tuple(agents),
        gaits=first.gaits,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and write its outputs; returns the exit code."""
    sources = agent_sources()
    args = parse_args(argv, sources)
    # checked before any episode runs: the base install has no figures or videos
    if not args.no_plots:
        require_installed("matplotlib", extra="viz", needed_by="the benchmark's figures (or pass --no-plots)")
    if args.video:
        require_installed("imageio", "matplotlib", extra="viz", needed_by="--video")
    tqdm = _progress_bar()
    started = time.perf_counter()
    agents: list[Agent] = [SineBaseline(), CPGBaseline()]
    if args.feedback:
        agents.append(NamedAgent(CPGBaseline(), FEEDBACK_CPG, {"generator": FEEDBACK_CPG}))
    pretrained: dict[str, Agent] = {}  # gait -> an agent run on that gait only
    for source in sources:
        on_every_gait, on_own_gait = source.agents(args)
        agents += on_every_gait
        pretrained |= on_own_gait
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    recorder = None
    if args.rerun is not None:
        from cpg_env.viz.rerun_log import RerunRecorder

        recorder = RerunRecorder(args.rerun)

    seeds = EpisodeFlags.seed_range(args)
    executor = executor_from_args(args)  # closed after the transitions
    n_episodes = (len(args.gaits) * len(agents) + len(pretrained)) * args.seeds
    with tqdm(total=n_episodes, desc="benchmark", unit="ep") as bar:

        def tick(row: dict) -> None:
            bar.set_postfix_str(f"{row['agent']} {row['gait']} seed {row['seed']}")
            bar.update()

        result = run_benchmark(
            agents,
            args.gaits,
            seeds,
            args.episode_s,
            warmup_s=args.warmup_s,
            contact_debounce_s=args.contact_debounce_s,
            recorder=recorder,
            on_episode=tick,
            executor=executor,
        )
        # A shipped policy only knows its own gait, so each runs alone on it.
        extra = [
            run_benchmark(
                [agent],
                [gait],
                seeds,
                args.episode_s,
                warmup_s=args.warmup_s,
                contact_debounce_s=args.contact_debounce_s,
                recorder=recorder,
                on_episode=tick,
                executor=executor,
            )
            for gait, agent in pretrained.items()
        ]
    if extra:
        result = merge_results(result, extra)
    write_csv(result.rows, out / "benchmark.csv")

    mode = "full" if args.full else "quick"
    report = [
        "# Gait benchmark",
        "",
        f"{mode}: {args.seeds} seed(s) ({seeds[0]}–{seeds[-1]}) × {args.episode_s:g} s per gait and agent; gait statistics after "
        f"{args.warmup_s:g} s warm-up, contacts debounced at {args.contact_debounce_s:g} s. Each gait runs at its "
        "tuned frequency (cpg_env/configs/mapping.yaml, else 1 Hz). Cells are mean ± std over seeds; CoT is inf when the "
        "robot went nowhere or backwards; 'fell' counts episodes ended by a fall. Footfalls are counted on the "
        "CPG's own cycle: 'entrained' counts seeds on which every leg lands 0.9–1.1 times per cycle, phase-locked "
        "(R >= 0.9), cleanly in >= 80 % of cycles and within 0.1 cycle of the table's lag behind LF; per-leg "
        "cells are means over seeds.",
        "",
        markdown_table(result.rows, BENCHMARK_COLUMNS, group_keys=("gait", "agent")),
        "",
        "## Acceptance",
        "",
        acceptance_markdown(gait_acceptance(result.rows)),
    ]

    if args.transitions:
        baselines = [a for a in agents if isinstance(a, SineBaseline | CPGBaseline)]
        # the seed's CPG switches its lags at once; the ramped one moves them over part of a cycle
        baselines.append(
            NamedAgent(CPGBaseline(), RAMPED_CPG, {"generator": "cpg", "switch_ramp_cycles": RAMP_CYCLES})
        )
        rows = []
        report += [
            "",
            "## Gait transitions",
            "",
            f"Each schedule names gaits only, so every gait runs with its own tuned mapping and frequency, "
            f"which the env switches with the gait; on seeds {seeds[0]}–{seeds[-1]}. '{RAMPED_CPG}' is the "
            f"CPG with its chain lags, mapping and frequency ramped over {RAMP_CYCLES:g} cycle at a switch "
            "(switch_ramp_cycles); the sine table and the seed's CPG take them at once. 'max hip step' is the "
            "largest change of any hip target between consecutive control steps (rad per 20 ms), in the 0.2 s "
            "after a switch and elsewhere. Cells are mean ± std over seeds; falls count episodes that fell "
            "after that switch and before the next, of those that reached it; the cycles until entrained "
            "are CPG cycles after the switch until a 3-cycle window of footfalls is entrained on the new gait.",
        ]
        for name, plan in SHIPPED_PLANS.items():
            plan_rows, first = transitions_over_seeds(
                baselines, plan, seeds, recorder=recorder, executor=executor
            )
            rows += [{"plan": name} | row for row in plan_rows]
            report += [
                "",
                f"### {name}: {plan.label()}, {plan.duration_s:g} s",
                "",
                transitions_summary_markdown(transitions_summary(plan_rows)),
            ]
            if not args.no_plots:
                save_figure(transition_figure(first), out / f"transitions_{name}.png")
        write_csv(rows, out / "transitions.csv")
    executor.close()
    if recorder is not None:
        recorder.close()

    if not args.no_plots:
        for gait in result.gaits:
            episodes = {
                name: result.episodes[(name, gait)]
                for name in result.agents
                if (name, gait) in result.episodes
            }
            save_figure(
                gait_diagram(
                    episodes, gait, start_s=args.warmup_s, contact_debounce_s=args.contact_debounce_s
                ),
                out / f"gait_{gait}.png",
            )
        save_figure(speed_bars(result.rows), out / "speed.png")
        save_figure(cost_of_transport_bars(result.rows), out / "cost_of_transport.png")

    if args.video:
        cpg = next(a for a in agents if isinstance(a, CPGBaseline))
        for gait in tqdm(args.gaits, desc="videos", unit="gait"):
            record_video(cpg, {"gait": gait, "time_limit_s": args.episode_s}, out / f"video_{gait}.mp4")

    elapsed_s = time.perf_counter() - started
    report += ["", f"Wall time: {elapsed_s:.1f} s."]
    (out / "benchmark.md").write_text("\n".join(report) + "\n")
    print("\n".join(report[4:]))
    print(f"\nwrote {out}/ in {elapsed_s:.1f} s", file=sys.stderr)
    return 0
