"""The robustness benchmark (``cpgquad robustness``): each agent up a ladder of each perturbation.

    cpgquad robustness                       # quick: trot and bound, 2 seeds, 8 s, a rung or two a ladder
    cpgquad robustness --full                # 10 fresh seeds x 20 s, trot pace bound pronk, every rung
    cpgquad robustness --ladders kick slope --pretrained --robust

Agents: the sine table, the open-loop CPG and the two feedback CPGs (whole-network and per-leg; zero residuals), and the trained
agents of the installed sources (``--pretrained``: the flat-ground residuals; ``--robust``: the
robust ones; ``--ppo RUN``), each policy on its own gait. Writes into ``--out`` (default
``results/robustness/``): ``robustness.csv`` (one row per episode), ``summary.csv``,
``robustness.md`` (fall rate with its 95 % interval, speed, share entrained, kicks recovered
within two cycles, per rung, gait and agent), ``falls_<gait>.png``, ``recovery.png`` and
``kicked_<gait>.png`` (each agent's footfalls through 1 m/s kicks, the first seed).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from cpg_env.batch.executor import add_executor_arguments, executor_from_args
from cpg_env.batch.tables import write_csv
from cpg_env.commands.benchmark import agent_sources
from cpg_env.core.contacts import DEFAULT_CONTACT_DEBOUNCE_S
from cpg_env.core.extras import require_installed
from cpg_env.core.gaits import gait_names
from cpg_env.lab.baselines import CPGBaseline, SineBaseline
from cpg_env.lab.episode_flags import EpisodeFlags
from cpg_env.lab.recovery import FIRST_KICK_S, KICK_EVERY_S, RECOVERED_WITHIN_CYCLES, RECOVERY_WINDOW_CYCLES
from cpg_env.lab.robustness import (
    LADDERS,
    breaking_kick,
    kicked_episodes,
    robustness_markdown,
    robustness_summary,
    run_robustness,
)
from cpg_env.lab.rollout import Agent, NamedAgent, agent_name, default_warmup_s

QUICK = {"seeds": 2, "first_seed": 0, "episode_s": 8.0, "gaits": ("trot", "bound")}
FULL = {"seeds": 10, "first_seed": 3000, "episode_s": 20.0, "gaits": ("trot", "pace", "bound", "pronk")}
"""``--full``: seeds 3000-3009, which neither the tuner (0..., 1000...) nor the gait benchmark
(2000...) has used; the issue's four gaits."""
FEEDBACK_CPG = "cpg_feedback"
LEG_FEEDBACK_CPG = "cpg_leg_feedback"
KICKED_DIAGRAM_M_S = 1.0
"""The kick of the footfall diagrams (``kicked_<gait>.png``): legged_gym's largest push."""
FLAGS = EpisodeFlags(seeds=None, first_seed=None, episode_s=None, out=Path("results/robustness"))


def parse_args(argv: Sequence[str] | None, sources: Sequence) -> argparse.Namespace:
    """The command line (the agent sources' flags included)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick", action="store_true", help="trot and bound, 2 seeds, 8 s, a rung or two a ladder (default)"
    )
    mode.add_argument("--full", action="store_true", help="10 fresh seeds x 20 s, four gaits, every rung")
    p.add_argument("--gaits", nargs="+", choices=gait_names(), help="gaits (default: the mode's)")
    p.add_argument(
        "--ladders", nargs="+", choices=list(LADDERS), default=list(LADDERS), help="ladders to climb"
    )
    FLAGS.add_to(p, seeds="seeds per rung, gait and agent (overrides the mode)")
    p.add_argument(
        "--contact-debounce-s", type=float, default=DEFAULT_CONTACT_DEBOUNCE_S, help="contact debounce (s)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    for source in sources:
        source.add_arguments(p)
    add_executor_arguments(p, workers=2)
    args = p.parse_args(argv)
    defaults = FULL if args.full else QUICK
    for key in ("seeds", "first_seed", "episode_s", "gaits"):
        if getattr(args, key) is None:
            setattr(args, key, defaults[key])
    FLAGS.check(p, args)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the robustness benchmark and write its outputs; returns the exit code."""
    sources = agent_sources()
    args = parse_args(argv, sources)
    if not args.no_plots:
        require_installed("matplotlib", extra="viz", needed_by="the robustness figures (or pass --no-plots)")
    started = time.perf_counter()
    agents: list[Agent] = [
        SineBaseline(),
        CPGBaseline(),
        NamedAgent(CPGBaseline(), FEEDBACK_CPG, {"generator": FEEDBACK_CPG}),
        NamedAgent(CPGBaseline(), LEG_FEEDBACK_CPG, {"generator": LEG_FEEDBACK_CPG}),
    ]
    own_gait: dict[str, list[Agent]] = {}
    for source in sources:
        on_every_gait, on_own_gait = source.agents(args)
        agents += on_every_gait
        for gait, agent in on_own_gait.items():
            own_gait.setdefault(gait, []).append(agent)
    rungs = {name: (LADDERS[name].rungs if args.full else LADDERS[name].quick) for name in args.ladders}
    seeds = EpisodeFlags.seed_range(args)
    warmup_s = default_warmup_s(args.episode_s)
    executor = executor_from_args(args)
    n = sum(len(v) for v in rungs.values()) * sum(len(agents) + len(own_gait.get(g, ())) for g in args.gaits)
    print(f"robustness: {n * len(seeds)} episodes on {executor!r}", file=sys.stderr)
    try:
        rows = run_robustness(
            agents, args.gaits, rungs, seeds, args.episode_s,
            own_gait_agents=own_gait, warmup_s=warmup_s, contact_debounce_s=args.contact_debounce_s,
            executor=executor,
        )  # fmt: skip
    finally:
        executor.close()
    summary = robustness_summary(rows)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "robustness.csv")
    write_csv(summary, out / "summary.csv")
    names = [agent_name(a) for a in agents]
    breaking = [
        f"- {gait}: " + ", ".join(f"{name} {breaking_kick(summary, gait, name):g} m/s" for name in names)
        for gait in args.gaits
        if "kick" in rungs
    ]
    report = [
        "# Robustness benchmark",
        "",
        f"{'full' if args.full else 'quick'}: seeds {seeds[0]}–{seeds[-1]}, {args.episode_s:g} s episodes; gait "
        f"statistics after {warmup_s:g} s. Kicks: a random horizontal direction, every {KICK_EVERY_S:g} s "
        f"from {FIRST_KICK_S:g} s; a kick "
        f"is recovered when a {RECOVERY_WINDOW_CYCLES}-cycle window of footfalls is entrained on the table "
        f"again within {RECOVERED_WITHIN_CYCLES} cycles of it (before the next kick; only kicks with "
        f"{KICK_EVERY_S:g} s of episode after them are scored). Falls are counted per episode with a 95 % "
        "Wilson interval; 'entrained' is the share of episodes whose footfalls after the warm-up are.",
        "",
        robustness_markdown(summary),
    ]
    if breaking:
        report += [
            "",
            "Smallest kick at which each agent falls on >= 50 % of episodes (nan: none up the ladder):",
            *breaking,
        ]
    elapsed_s = time.perf_counter() - started
    report += ["", f"Wall time: {elapsed_s:.1f} s."]
    (out / "robustness.md").write_text("\n".join(report) + "\n")
    if not args.no_plots:
        from cpg_env.viz.plots import gait_diagram, save_figure
        from cpg_env.viz.robustness_plots import fall_rate_figure, recovery_figure

        for gait in args.gaits:
            save_figure(fall_rate_figure(summary, gait), out / f"falls_{gait}.png")
        if "kick" in rungs:
            save_figure(recovery_figure(summary), out / "recovery.png")
            for gait in args.gaits:  # how each agent's feet take the kicks, on the first seed
                episodes = kicked_episodes(
                    [*agents, *own_gait.get(gait, ())], gait, KICKED_DIAGRAM_M_S, seeds[0], args.episode_s
                )
                start_s = FIRST_KICK_S - 1.0
                figure = gait_diagram(
                    episodes, gait, start_s=start_s, span_s=min(7.0, args.episode_s - start_s)
                )
                save_figure(figure, out / f"kicked_{gait}.png")
    print("\n".join(report[2:]))
    print(f"\nwrote {out}/ in {elapsed_s:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
