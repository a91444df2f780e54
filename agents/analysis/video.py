"""Videos of the shipped residual policies, each robot beside its footfall diagram (``cpgquad video-pretrained``).

As ``cpgquad video`` films the hand-tuned CPG: one episode per clip, the footfall diagram beside the robot.

    python -m agents.analysis.video --pretrained trot pace --episode-s 20 --out results/videos
    python -m agents.analysis.video --pretrained multi_gait --gaits trot pace bound
    python -m agents.analysis.video --gaits trot pace          # no --pretrained: the hand-tuned CPG's clips

``--pretrained NAME ...`` films each named shipped policy: a gait's policy on its own gait, into
``video_pretrained_<gait>.mp4``; the multi-gait policy (``multi_gait``) on each of ``--gaits``, into
``video_pretrained_multi_gait_<gait>.mp4``. Without it the clips are the CPG's, ``video_<gait>.mp4``
(cpg_env cannot load a policy: it never imports agents, hence this module).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from agents.pretrained import MULTI_GAIT, PretrainedNotFoundError, as_agent, list_pretrained, load_pretrained
from cpg_env.cli import invoked_as
from cpg_env.lab.baselines import CPGBaseline
from cpg_env.viz.video import add_video_arguments, check_video_arguments, record_gait_videos, video_options

PRETRAINED_PREFIX = "video_pretrained_"
"""File-name prefix of a shipped policy's clips (the CPG's are ``video_<gait>.mp4``)."""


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
    add_video_arguments(parser)
    return check_video_arguments(parser, parser.parse_args(argv))


def main(argv: Sequence[str] | None = None) -> int:
    """Film the named shipped policies (or the hand-tuned CPG); returns the exit code."""
    args = parse_args(argv)
    options = video_options(args)
    if args.pretrained is None:
        record_gait_videos(CPGBaseline(), args.gaits, args.out, args.episode_s, **options)
        return 0
    try:
        policies = {name: load_pretrained(name) for name in dict.fromkeys(args.pretrained)}
    except PretrainedNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for name, policy in policies.items():
        agent = as_agent(policy, f"pretrained:{name}")
        if name == MULTI_GAIT:
            record_gait_videos(
                agent, args.gaits, args.out, args.episode_s, f"{PRETRAINED_PREFIX}{name}_", **options
            )
        else:
            record_gait_videos(agent, [name], args.out, args.episode_s, PRETRAINED_PREFIX, **options)
    return 0


__all__ = ["PRETRAINED_PREFIX", "main", "parse_args"]

if __name__ == "__main__":
    sys.exit(main())
