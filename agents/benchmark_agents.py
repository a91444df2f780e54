"""The trained agents ``cpgquad benchmark`` can add: ``--ppo RUN_DIR ...`` (trained runs) and
``--pretrained [GAIT ...]`` (the shipped policies) and ``--robust [GAIT ...]`` (the shipped robust
ones), registered as entry points of the group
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
    return NamedAgent(policy, name=f"ppo:{run_dir.resolve().name}", env_kwargs=policy.task_env_kwargs())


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
    """``--pretrained [GAIT ...]``: the shipped residual policies, each on its own gait (and
    ``--robust [GAIT ...]``, the same for the policies of the ``robust`` variant)."""

    def __init__(self, flag: str = "pretrained", variant: str = "flat") -> None:
        self.flag, self.variant = flag, variant

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare ``--<flag>`` and ``--<flag>-dir``."""
        what = (
            "shipped residual policies"
            if self.variant == "flat"
            else f"shipped {self.variant} residual policies"
        )
        parser.add_argument(
            f"--{self.flag}",
            nargs="*",
            metavar="GAIT",
            help=f"add the {what} (all, or these gaits), each on its own gait, as the agent {self.flag!r}",
        )
        parser.add_argument(
            f"--{self.flag}-dir", type=Path, help="folder of shipped policies (default: agents/pretrained)"
        )

    def agents(self, args: argparse.Namespace) -> tuple[list[Agent], dict[str, Agent]]:
        """Gait -> shipped policy for ``--<flag>`` (none named: every shipped gait among --gaits)."""
        named = getattr(args, self.flag)
        if named is None:
            return [], {}
        from agents.pretrained import (
            PRETRAINED_DIR,
            PretrainedNotFoundError,
            list_pretrained,
            pretrained_agents,
            variant_root,
        )

        flag = f"--{self.flag}"
        root = getattr(args, f"{self.flag}_dir") or PRETRAINED_DIR
        named = list(named)
        outside = [g for g in named if g not in args.gaits]
        if outside:
            raise SystemExit(f"{flag} {' '.join(outside)}: not among --gaits {' '.join(args.gaits)}")
        folder = variant_root(root, self.variant)
        gaits = named or [g for g in list_pretrained(folder) if g in args.gaits]
        if not gaits:
            raise SystemExit(f"{flag}: no shipped policy in {folder} for --gaits {' '.join(args.gaits)}")
        try:
            return [], dict(pretrained_agents(gaits, root, name=self.flag, variant=self.variant))
        except PretrainedNotFoundError as err:
            raise SystemExit(f"{flag}: {err}") from err


PPO_RUNS = PPORuns()
PRETRAINED = Pretrained()
ROBUST = Pretrained("robust", "robust")
