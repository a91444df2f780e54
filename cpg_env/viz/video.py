"""Videos of the hand-tuned CPG's gaits, each robot beside its footfall diagram (``cpgquad video``).

A recorder that keeps the poses of control steps, and one episode rendered into an mp4 with its
footfall diagram beside the robot.

The hand-tuned CPG's gaits as videos, one ``video_<gait>.mp4`` each (also ``cpgquad-video``)::

    python -m cpg_env.viz.video --gaits trot pace --episode-s 20 --out results/videos
    python -m cpg_env.viz.video --gaits trot --seed 3 --width 640 --height 480 --no-diagram

(a shipped residual policy's: ``python -m agents.analysis.video --pretrained trot``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cpg_env.cli import invoked_as
from cpg_env.core.extras import require
from cpg_env.lab.rollout import Agent, make_env, rollout


def fast_render_flags(renderer: Any) -> None:
    """Turn off shadows and reflections in a ``mujoco.Renderer``'s scene, which software GL
    (Mesa) pays for on every frame. ghostdog.xml already renders almost none of either (its
    ``shadowsize`` is 0, its floor has no reflectance), so there this saves little (measured:
    ~24 ms of CPU per 480 x 360 frame with or without); it keeps videos cheap on other models."""
    import mujoco

    flags = renderer.scene.flags
    flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False


class StateRecorder:
    """A :class:`cpg_env.lab.rollout.Recorder` that keeps the pose (``qpos``) of every ``every``-th
    sample, so that the episode can be rendered after the fact (:func:`record_video`)."""

    def __init__(self, every: int = 2) -> None:
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        self.every = int(every)
        self.frames: list[tuple[int, np.ndarray]] = []
        """(sample index in the rollout's trace, qpos) per frame."""
        self._sample = 0

    def begin_episode(
        self, env: gym.Env, observation: np.ndarray, info: Mapping[str, Any], label: str
    ) -> None:
        """Keep the reset pose."""
        self.frames, self._sample = [(0, env.data.qpos.copy())], 0

    def record_step(
        self,
        env: gym.Env,
        observation: np.ndarray,
        action: np.ndarray,
        reward: float,
        info: Mapping[str, Any],
    ) -> None:
        """Keep this step's pose if it is on the frame grid."""
        if info.get("termination_reason") == "non_finite":
            return  # the env has reset its physics; the trace leaves this step out too
        self._sample += 1
        if self._sample % self.every == 0:
            self.frames.append((self._sample, env.data.qpos.copy()))

    def end_episode(self, env: gym.Env) -> None:
        """Nothing to flush."""


def record_video(
    agent: Agent,
    env_kwargs: Mapping[str, Any],
    path: str | Path,
    seed: int = 0,
    *,
    every: int = 2,
    width: int = 480,
    height: int = 360,
    diagram: bool = True,
    diagram_width: int | None = None,
    window_s: float = 3.0,
    ahead_s: float = 1.0,
) -> Path:
    """Render one episode from the env's tracking camera into an mp4 (real-time playback).

    With ``diagram`` each frame is the robot (``width`` x ``height``) on the left and, on the
    right (``diagram_width``, by default ``width``), a footfall strip chart of the last
    ``window_s`` seconds (:class:`cpg_env.viz.footfall_panel.FootfallPanel`): per leg its stance
    (black, debounced; raw contacts in grey), the CPG's cycle starts (blue), the table's target
    touchdowns (red triangles, also ``ahead_s`` into the future) and the episode's verdict.

    The episode is run first, keeping each frame's pose, and rendered after it (the diagram's
    targets and verdict need the whole episode), with shadows and reflections off.
    """
    import mujoco

    imageio = require("imageio.v2", extra="viz", needed_by="writing a video")

    from cpg_env.viz.footfall_panel import FootfallPanel

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs = dict(env_kwargs) | {"render_mode": "rgb_array", "width": width, "height": height}
    env = make_env(agent, kwargs)
    base = env.unwrapped
    fps = 1.0 / (base.dt * every)
    try:
        states = StateRecorder(every)
        trace, extras = rollout(env, agent, seed, recorder=states)
        panel = None
        if diagram:
            panel_width = width if diagram_width is None else int(diagram_width)
            panel = FootfallPanel(trace, extras, panel_width, height, window_s=window_s, ahead_s=ahead_s)
        fast_render_flags(base._frames.renderer)  # (made now: the env makes it at the first frame)
        model, data = base.model, base.data
        with imageio.get_writer(path, fps=fps, macro_block_size=1) as writer:
            for sample, qpos in states.frames:
                data.qpos[:] = qpos
                mujoco.mj_forward(model, data)
                frame = env.render()
                if panel is not None:
                    frame = np.concatenate([frame, panel.draw(sample)], axis=1)
                writer.append_data(frame)
    finally:
        env.close()
    return path


DEFAULT_OUT = Path("results") / "videos"
"""Where the command line writes its clips unless ``--out`` says otherwise."""


def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of every video command line: gaits, episode, seed, frame size, diagram, folder."""
    from cpg_env.core.gaits import gait_names

    parser.add_argument(
        "--gaits",
        nargs="+",
        choices=gait_names(),
        default=list(gait_names()),
        metavar="GAIT",
        help=f"gaits to film, one clip each (default: all: {' '.join(gait_names())})",
    )
    parser.add_argument(
        "--episode-s", type=float, default=20.0, help="episode length in seconds (default 20)"
    )
    parser.add_argument("--seed", type=int, default=0, help="the episode's reset seed (default 0)")
    parser.add_argument(
        "--width", type=int, default=480, help="width of the robot's view in pixels (default 480)"
    )
    parser.add_argument("--height", type=int, default=360, help="frame height in pixels (default 360)")
    parser.add_argument(
        "--no-diagram", action="store_true", help="the robot alone, without the footfall diagram beside it"
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"folder of the clips (default {DEFAULT_OUT})"
    )


def check_video_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
    """``args`` after :func:`add_video_arguments`'s options are checked (a usage error otherwise)."""
    if not args.episode_s > 0:
        parser.error(f"--episode-s must be > 0, got {args.episode_s:g}")
    if args.width < 1 or args.height < 1:
        parser.error(f"--width and --height must be >= 1, got {args.width} x {args.height}")
    if args.seed < 0:
        parser.error(f"--seed must be >= 0, got {args.seed}")
    return args


def video_options(args: argparse.Namespace) -> dict[str, Any]:
    """:func:`record_video`'s keyword arguments from :func:`add_video_arguments`'s options."""
    return {"seed": args.seed, "width": args.width, "height": args.height, "diagram": not args.no_diagram}


def record_gait_videos(
    agent: Agent,
    gaits: Sequence[str],
    out: str | Path,
    episode_s: float,
    prefix: str = "video_",
    **options: Any,
) -> list[Path]:
    """One :func:`record_video` clip per gait, ``out/<prefix><gait>.mp4``, each path printed as it is written."""
    paths = []
    for gait in gaits:
        started = time.perf_counter()
        path = record_video(
            agent,
            {"gait": gait, "time_limit_s": float(episode_s)},
            Path(out) / f"{prefix}{gait}.mp4",
            **options,
        )
        print(f"{path} ({time.perf_counter() - started:.1f} s)", flush=True)
        paths.append(path)
    return paths


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line."""
    parser = argparse.ArgumentParser(
        prog=" ".join(invoked_as(["python", "-m", "cpg_env.viz.video"])),  # "cpgquad video" under the CLI
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_video_arguments(parser)
    return check_video_arguments(parser, parser.parse_args(argv))


def main(argv: Sequence[str] | None = None) -> int:
    """Film the hand-tuned CPG on each gait; returns the exit code."""
    from cpg_env.lab.baselines import CPGBaseline

    args = parse_args(argv)
    record_gait_videos(CPGBaseline(), args.gaits, args.out, args.episode_s, **video_options(args))
    return 0


__all__ = [
    "DEFAULT_OUT",
    "StateRecorder",
    "add_video_arguments",
    "check_video_arguments",
    "fast_render_flags",
    "main",
    "parse_args",
    "record_gait_videos",
    "record_video",
    "video_options",
]

if __name__ == "__main__":
    sys.exit(main())
