"""Videos of the hand-tuned CPG's gaits, each robot beside its footfall diagram (``cpgquad video``).

A recorder that keeps the poses of control steps, and one episode rendered into an mp4 with its
footfall diagram beside the robot.

The hand-tuned CPG's gaits as videos, one ``video_<gait>.mp4`` each (also ``cpgquad-video``)::

    python -m cpg_env.viz.video --gaits trot pace --episode-s 20 --out results/videos
    python -m cpg_env.viz.video --gaits trot --seed 3 --width 640 --height 480 --no-diagram
    python -m cpg_env.viz.video --gaits trot --fps 25     # every other control step

Clips play in real time at the env's ``render_fps`` (1 / dt: 50 fps at the default 20 ms step),
or at ``--fps``, which must divide it (a rate that does not is refused, with the rates there are).
The clip's title (its mp4 title tag and the diagram's) names the agent: the hand-tuned CPG and its
generator, or a trained policy.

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

    def __init__(self, every: int = 1) -> None:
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


def frame_step(render_fps: int, fps: int | None) -> int:
    """Control steps per video frame for a clip at ``fps`` of an env that renders at ``render_fps``
    (its ``metadata["render_fps"]``, 1 / dt); None is every step, a clip at ``render_fps``.

    Frames are taken every k-th step, so ``fps`` must be ``render_fps / k`` for a whole k: any
    other rate is refused (naming the rates there are) rather than rounded, since a rounded rate
    would play the episode faster or slower than real time. (The env rounds 1 / dt to a whole
    ``render_fps``: only a dt whose inverse is whole, as the default 20 ms, plays exactly in real time.)
    """
    if fps is None:
        return 1
    if isinstance(fps, bool) or not isinstance(fps, int) or fps < 1:
        raise ValueError(f"fps must be a whole number >= 1, got {fps!r}")
    if render_fps % fps:
        rates = ", ".join(str(render_fps // k) for k in range(1, render_fps + 1) if render_fps % k == 0)
        raise ValueError(
            f"fps {fps} does not divide the env's render_fps {render_fps} (frames are whole control "
            f"steps apart); choose one of {rates}"
        )
    return render_fps // fps


def record_video(
    agent: Agent,
    env_kwargs: Mapping[str, Any],
    path: str | Path,
    seed: int = 0,
    *,
    fps: int | None = None,
    width: int = 480,
    height: int = 360,
    diagram: bool = True,
    diagram_width: int | None = None,
    window_s: float = 3.0,
    ahead_s: float = 1.0,
) -> Path:
    """Render one episode from the env's tracking camera into an mp4 (real-time playback).

    The clip runs at the env's ``metadata["render_fps"]`` (one frame per control step, 50 fps at
    the default 20 ms step), or at ``fps``, a rate that divides it (every k-th step, see
    :func:`frame_step`). Its title (the mp4's ``title`` tag) and the diagram's say who drove the
    robot (:func:`cpg_env.lab.baselines.agent_title`): the hand-tuned CPG and its generator, the
    sine table, or a trained policy by its name.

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

    from cpg_env.lab.baselines import agent_title
    from cpg_env.viz.footfall_panel import FootfallPanel

    path = Path(path)
    kwargs = dict(env_kwargs) | {"render_mode": "rgb_array", "width": width, "height": height}
    env = make_env(agent, kwargs)
    base = env.unwrapped
    try:
        render_fps = int(base.metadata["render_fps"])
        every = frame_step(render_fps, fps)  # a bad rate is refused before the episode is run
        path.parent.mkdir(parents=True, exist_ok=True)
        states = StateRecorder(every)
        trace, extras = rollout(env, agent, seed, recorder=states)
        title = agent_title(agent, extras.generator)
        panel = None
        if diagram:
            panel_width = width if diagram_width is None else int(diagram_width)
            panel = FootfallPanel(
                trace, extras, panel_width, height, window_s=window_s, ahead_s=ahead_s, agent=title
            )
        fast_render_flags(base._frames.renderer)  # (made now: the env makes it at the first frame)
        model, data = base.model, base.data
        tag = ["-metadata", f"title={title}: {extras.gait}, seed {seed}"]
        with imageio.get_writer(
            path, fps=render_fps / every, macro_block_size=1, output_params=tag
        ) as writer:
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
        "--fps",
        type=int,
        default=None,
        help="frames per second: a rate that divides the env's render_fps, 1 / dt (default: render_fps, "
        "50 at the default 20 ms step, a frame per control step; e.g. 25 keeps every other step)",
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
    if args.fps is not None:
        from cpg_env.core.env import CPGQuadEnv

        try:  # against the default step's rate (an agent's own dt is checked again when it is filmed)
            frame_step(int(CPGQuadEnv.metadata["render_fps"]), args.fps)
        except ValueError as error:
            parser.error(f"--{error}")
    return args


def video_options(args: argparse.Namespace) -> dict[str, Any]:
    """:func:`record_video`'s keyword arguments from :func:`add_video_arguments`'s options."""
    return {
        "seed": args.seed,
        "fps": args.fps,
        "width": args.width,
        "height": args.height,
        "diagram": not args.no_diagram,
    }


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
    "frame_step",
    "main",
    "parse_args",
    "record_gait_videos",
    "record_video",
    "video_options",
]

if __name__ == "__main__":
    sys.exit(main())
