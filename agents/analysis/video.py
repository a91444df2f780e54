"""Videos of the shipped residual policies, each robot beside its footfall diagram (``cpgquad video-pretrained``).

As ``cpgquad video`` films the hand-tuned CPG: one episode per clip, the footfall diagram beside the robot.

    python -m agents.analysis.video --pretrained trot pace --episode-s 20 --out results/videos
    python -m agents.analysis.video --pretrained multi_gait --gaits trot pace bound
    python -m agents.analysis.video --run runs/CPGQuad-v0__ppo_residual_trot__0__<time> --fps 25
    python -m agents.analysis.video --run runs/<run>/best      # a run's best evaluated checkpoint
    python -m agents.analysis.video --gaits trot pace          # neither: the hand-tuned CPG's clips

``--pretrained NAME ...`` films each named shipped policy: a gait's policy on its own gait, into
``video_pretrained_<gait>.mp4``; the multi-gait policy (``multi_gait``) on each of ``--gaits``, into
``video_pretrained_multi_gait_<gait>.mp4``. ``--run PATH ...`` films trained runs the same way (a
run folder's newest checkpoint, or a checkpoint folder such as ``best/``), into
``video_ppo_<run>_<gait>.mp4``. Without either the clips are the CPG's, ``video_<gait>.mp4``
(cpg_env cannot load a policy: it never imports agents, hence this module). Each clip's title
names its agent: ``trained policy pretrained:trot``, ``trained policy ppo:<run folder>``, or the
hand-tuned CPG; the frame rate is the env's ``render_fps`` unless ``--fps`` says otherwise.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from agents.agent import ResidualPolicyAgent
from agents.pretrained import MULTI_GAIT, PretrainedNotFoundError, as_agent, list_pretrained, load_pretrained
from agents.runs import CheckpointReadError, load_agent, run_label
from cpg_env.cli import invoked_as
from cpg_env.lab.baselines import CPGBaseline
from cpg_env.viz.video import add_video_arguments, check_video_arguments, record_gait_videos, video_options

PRETRAINED_PREFIX = "video_pretrained_"
"""File-name prefix of a shipped policy's clips (the CPG's are ``video_<gait>.mp4``)."""
RUN_PREFIX = "video_ppo_"
"""File-name prefix of a trained run's clips (``video_ppo_<run>_<gait>.mp4``)."""


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line."""
    # "cpgquad video-pretrained" under the CLI
    parser = argparse.ArgumentParser(
        prog=" ".join(invoked_as(["python", "-m", "agents.analysis.video"])),
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--pretrained",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"shipped policies to film: gaits, or {MULTI_GAIT} (on each of --gaits); "
        f"shipped: {' '.join(list_pretrained()) or 'none'}",
    )
    parser.add_argument(
        "--run",
        nargs="+",
        type=Path,
        default=None,
        metavar="PATH",
        help="trained runs to film: run folders (their newest checkpoint) or checkpoint folders (e.g. <run>/best)",
    )
    add_video_arguments(parser)
    return check_video_arguments(parser, parser.parse_args(argv))


def _film(
    policy: ResidualPolicyAgent, name: str, gaits: Sequence[str], prefix: str, args: argparse.Namespace
) -> None:
    """One clip per gait of a loaded policy, named ``name`` in its titles."""
    record_gait_videos(as_agent(policy, name), gaits, args.out, args.episode_s, prefix, **video_options(args))


def main(argv: Sequence[str] | None = None) -> int:
    """Film the named shipped policies and trained runs (or the hand-tuned CPG); returns the exit code."""
    args = parse_args(argv)
    if args.pretrained is None and args.run is None:
        record_gait_videos(CPGBaseline(), args.gaits, args.out, args.episode_s, **video_options(args))
        return 0
    try:  # every policy loads before the first clip is filmed
        policies = {name: load_pretrained(name) for name in dict.fromkeys(args.pretrained or ())}
        runs = {run_label(path): load_agent(path) for path in dict.fromkeys(args.run or ())}
    except (PretrainedNotFoundError, FileNotFoundError, CheckpointReadError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for name, policy in policies.items():
        multi = name == MULTI_GAIT
        prefix = f"{PRETRAINED_PREFIX}{name}_" if multi else PRETRAINED_PREFIX
        _film(policy, f"pretrained:{name}", args.gaits if multi else [name], prefix, args)
    for label, policy in runs.items():
        if policy.config is None:
            print(
                f"error: {label} has no config.yaml beside its checkpoint; cannot tell its gait",
                file=sys.stderr,
            )
            return 2
        env = policy.config.env
        prefix = f"{RUN_PREFIX}{label.replace('/', '_')}_"
        _film(policy, f"ppo:{label}", args.gaits if env.multi_gait else [env.gait], prefix, args)
    return 0


__all__ = ["PRETRAINED_PREFIX", "RUN_PREFIX", "main", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
