"""The trained agents ``cpgquad benchmark`` can add: ``--ppo RUN_DIR ...`` (trained runs) and
``--pretrained [GAIT ...]`` (the shipped policies), registered as entry points of the group
``cpgquad.benchmark_agents`` (see :class:`cpg_env.commands.benchmark.AgentSource`), since the
benchmark, in ``cpg_env``, may not import ``agents``.

Nothing here imports torch until the flags ask for a policy, so the benchmark's ``--help`` stays quick.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cpg_env.lab.rollout import Agent, NamedAgent


def load_ppo(run_dir: Path) -> NamedAgent:
    """A trained residual-PPO run as an agent named ``ppo:<run folder>``."""
    try:
        from agents.runs import load_agent
    except ImportError as err:  # torch or stable-baselines3 missing
        raise SystemExit(f"--ppo {run_dir}: a trained policy cannot load here: {err}") from err
    try:
        policy = load_agent(run_dir)
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(f"--ppo {run_dir}: {err}") from err
    env_kwargs = policy.config.env.env_kwargs() if policy.config is not None else {}
    return NamedAgent(policy, name=f"ppo:{run_dir.resolve().name}", env_kwargs=env_kwargs)


class PPORuns:
    """``--ppo RUN_DIR ...``: trained residual-PPO runs, each on every gait."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare ``--ppo``."""
        parser.add_argument(
            "--ppo", nargs="+", type=Path, default=[], metavar="RUN_DIR", help="trained residual-PPO runs"
        )

    def agents(self, args: argparse.Namespace) -> tuple[list[Agent], dict[str, Agent]]:
        """The runs of ``--ppo``, on every gait."""
        return [load_ppo(run) for run in args.ppo], {}


class Pretrained:
    """``--pretrained [GAIT ...]``: the shipped residual policies, each on its own gait."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare ``--pretrained`` and ``--pretrained-dir``."""
        parser.add_argument(
            "--pretrained",
            nargs="*",
            metavar="GAIT",
            help="add the shipped residual policies (all, or these gaits), each on its own gait",
        )
        parser.add_argument(
            "--pretrained-dir", type=Path, help="folder of shipped policies (default: agents/pretrained)"
        )

    def agents(self, args: argparse.Namespace) -> tuple[list[Agent], dict[str, Agent]]:
        """Gait -> shipped policy for ``--pretrained`` (none named: every shipped gait among --gaits)."""
        if args.pretrained is None:
            return [], {}
        from agents.pretrained import (
            PRETRAINED_DIR,
            PretrainedNotFoundError,
            list_pretrained,
            pretrained_agents,
        )

        root = args.pretrained_dir or PRETRAINED_DIR
        named = list(args.pretrained)
        outside = [g for g in named if g not in args.gaits]
        if outside:
            raise SystemExit(f"--pretrained {' '.join(outside)}: not among --gaits {' '.join(args.gaits)}")
        gaits = named or [g for g in list_pretrained(root) if g in args.gaits]
        if not gaits:
            raise SystemExit(f"--pretrained: no shipped policy in {root} for --gaits {' '.join(args.gaits)}")
        try:
            return [], dict(pretrained_agents(gaits, root))
        except PretrainedNotFoundError as err:
            raise SystemExit(f"--pretrained: {err}") from err


PPO_RUNS = PPORuns()
PRETRAINED = Pretrained()
