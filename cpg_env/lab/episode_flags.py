"""The episode flags the commands share (``--seeds``, ``--first-seed``, ``--episode-s``, ``--out``),
declared once, as CleanRL's ``Args``: a dataclass with one line of help per field.

    flags = EpisodeFlags(seeds=10, first_seed=100, episode_s=20.0, out=Path("results/x"))
    flags.add_to(parser)                        # the four flags, with these defaults
    args = flags.check(parser, parser.parse_args(argv))
    range(args.first_seed, args.first_seed + args.seeds)   # = EpisodeFlags.seed_range(args)
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class EpisodeFlags:
    """A command's defaults for the shared flags; a field set to ``None`` leaves its default to the
    command (it is resolved after parsing, as ``benchmark``'s ``--quick``/``--full`` do)."""

    seeds: int | None = 10
    """Seeds per agent (and gait): first-seed, first-seed + 1, ..."""
    first_seed: int | None = 0
    """The first of the seeds."""
    episode_s: float | None = 20.0
    """Episode length in simulated seconds."""
    out: Path | None = None
    """Output folder."""
    first_seed_flag: bool = True
    """Whether the command takes ``--first-seed`` (a sweep runs seeds 0..n-1)."""

    def add_to(self, parser: argparse.ArgumentParser, **help_overrides: str) -> None:
        """Declare the flags on ``parser`` with these defaults; ``help_overrides`` (field name ->
        text) says what a flag means for this command, where the field's line is not enough."""
        helps = _FIELD_HELP | help_overrides
        for name in ("seeds", "first_seed", "episode_s", "out"):
            default = getattr(self, name)
            if default is not None:
                helps[name] += " (default: %(default)s)"
        parser.add_argument("--seeds", type=int, default=self.seeds, help=helps["seeds"])
        if self.first_seed_flag:
            parser.add_argument("--first-seed", type=int, default=self.first_seed, help=helps["first_seed"])
        parser.add_argument("--episode-s", type=float, default=self.episode_s, help=helps["episode_s"])
        parser.add_argument("--out", type=Path, default=self.out, help=helps["out"])

    def check(self, parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
        """``args`` if its flags are in range; else ``parser.error`` naming the bad values."""
        bad = []
        if args.seeds is not None and args.seeds < 1:
            bad.append(f"--seeds {args.seeds} (must be >= 1)")
        if self.first_seed_flag and args.first_seed is not None and args.first_seed < 0:
            bad.append(f"--first-seed {args.first_seed} (must be >= 0)")
        if args.episode_s is not None and not args.episode_s > 0:
            bad.append(f"--episode-s {args.episode_s:g} (must be > 0)")
        if bad:
            parser.error("; ".join(bad))
        return args

    @staticmethod
    def seed_range(args: argparse.Namespace) -> range:
        """The seeds the parsed flags name: ``--first-seed`` (0 without it) and the ``--seeds`` after it."""
        first = getattr(args, "first_seed", 0)
        return range(first, first + args.seeds)


_FIELD_HELP = {
    "seeds": "seeds per agent (first-seed, first-seed + 1, ...)",
    "first_seed": "the first of the seeds",
    "episode_s": "episode length in simulated seconds",
    "out": "output folder",
}
"""The fields' help lines (their docstrings, for argparse)."""
