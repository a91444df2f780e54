"""The docs' gait gallery clips: a short looping GIF of each gait, the hand-tuned CPG and its shipped
residual policy (``python -m agents.analysis.gallery``, or ``scripts/make_gallery.py``).

The clips are the documentation's assets (``docs/gallery/clips/``, committed), so they are kept
small: a few seconds of a settled gait, a small frame, a low frame rate, no footfall panel (the
gait's page shows the benchmark's footfall diagram beside it)::

    MUJOCO_GL=egl python -m agents.analysis.gallery --out docs/gallery/clips
    MUJOCO_GL=egl python -m agents.analysis.gallery --gaits trot pace --seconds 3 --width 240 --height 180

It lives in ``agents`` because the residual's clips need a loaded policy, which ``cpg_env`` never imports.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.pretrained import MULTI_GAIT, as_agent, list_pretrained, load_pretrained
from cpg_env.cli import invoked_as
from cpg_env.core.extras import require
from cpg_env.core.gaits import gait_names
from cpg_env.lab.baselines import CPGBaseline
from cpg_env.lab.rollout import Agent, make_env, rollout
from cpg_env.viz.video import StateRecorder, fast_render_flags

DEFAULT_OUT = Path("docs") / "gallery" / "clips"
"""Where the clips go unless ``--out`` says otherwise: the docs' gallery assets."""


@dataclass(frozen=True)
class ClipSettings:
    """What one gallery clip shows: which seconds of which episode, at what size and frame rate."""

    seed: int = 2000
    """The episode's reset seed (2000: the benchmark's first acceptance seed)."""
    start_s: float = 4.0
    """Simulated time of the first frame: past the start-up, so that the clip loops a settled gait."""
    seconds: float = 3.0
    """Length of the clip in simulated (and played-back) seconds."""
    width: int = 240
    """Frame width in pixels."""
    height: int = 180
    """Frame height in pixels."""
    every: int = 4
    """Keep every ``every``-th control step: at the env's 50 Hz, 4 gives 12.5 frames per second."""

    def __post_init__(self) -> None:
        for name in ("width", "height", "every"):
            if getattr(self, name) < 1:
                raise ValueError(f"ClipSettings.{name} must be >= 1, got {getattr(self, name)!r}")
        if not self.seconds > 0:
            raise ValueError(f"ClipSettings.seconds must be > 0, got {self.seconds!r}")
        if not self.start_s >= 0:
            raise ValueError(f"ClipSettings.start_s must be >= 0, got {self.start_s!r}")
        if self.seed < 0:
            raise ValueError(f"ClipSettings.seed must be >= 0, got {self.seed!r}")


def clip_frames(
    agent: Agent, env_kwargs: Mapping[str, Any], settings: ClipSettings
) -> tuple[list[np.ndarray], float]:
    """The clip's frames (RGB, ``height`` x ``width`` x 3) and its frame rate in frames per second.

    The episode runs first, keeping poses (:class:`cpg_env.viz.video.StateRecorder`), and only the
    poses in ``[start_s, start_s + seconds)`` are rendered, with shadows and reflections off. An
    episode that ends (a fall) before ``start_s + seconds`` is an error naming the gait and seed,
    so that a gallery never shows a shorter clip without saying so.
    """
    import mujoco

    end_s = settings.start_s + settings.seconds
    kwargs = dict(env_kwargs) | {
        "render_mode": "rgb_array",
        "width": settings.width,
        "height": settings.height,
        "time_limit_s": end_s + 0.1,  # a step past the last frame, so that the last frame is a full step's
    }
    env = make_env(agent, kwargs)
    base = env.unwrapped
    try:
        states = StateRecorder(settings.every)
        trace, _ = rollout(env, agent, settings.seed, recorder=states)
        if trace.t_s[-1] < end_s - 1e-9:
            raise RuntimeError(
                f"the {kwargs.get('gait')} episode (seed {settings.seed}) ended at {trace.t_s[-1]:.2f} s, "
                f"before the clip's end at {end_s:g} s"
            )
        fast_render_flags(base._frames.renderer)  # (made now: the env makes it at the first frame)
        frames = []
        for sample, qpos in states.frames:
            if not settings.start_s - 1e-9 <= trace.t_s[sample] < end_s - 1e-9:
                continue
            base.data.qpos[:] = qpos
            mujoco.mj_forward(base.model, base.data)
            frames.append(np.asarray(env.render()).copy())
        fps = 1.0 / (base.dt * settings.every)
    finally:
        env.close()
    return frames, fps


def write_gif(frames: Sequence[np.ndarray], fps: float, path: str | Path, colors: int = 64) -> Path:
    """Write frames as a GIF that loops forever, each frame shown ``1 / fps`` seconds.

    Every frame shares one palette of ``colors`` colours, taken from a sample of the frames, and
    none is dithered: the tracking camera moves the checkered floor under every pixel, so
    dithering noise would change every pixel of every frame and triple the file.
    """
    if not frames:
        raise ValueError(f"no frames to write to {path}")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    if not 2 <= colors <= 256:
        raise ValueError(f"colors must be in 2..256 (a GIF palette), got {colors!r}")
    pil = require("PIL.Image", extra="viz", needed_by="writing a GIF")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sample = pil.fromarray(np.concatenate(list(frames[:: max(1, len(frames) // 6)]), axis=0))
    palette = sample.quantize(colors=colors, method=pil.Quantize.MEDIANCUT, dither=pil.Dither.NONE)
    images = [pil.fromarray(np.asarray(f)).quantize(palette=palette, dither=pil.Dither.NONE) for f in frames]
    # GIF stores delays in hundredths of a second: 80 ms (12.5 fps) is exact
    images[0].save(
        path, format="GIF", save_all=True, append_images=images[1:], duration=round(1000.0 / fps), loop=0,
        optimize=True,
    )  # fmt: skip
    return path


def gallery_agents(
    gait: str, residual: bool = False, pretrained_root: str | Path | None = None
) -> dict[str, tuple[Agent, dict[str, Any]]]:
    """The agents filmed for a gait, by clip name: ``cpg`` (the hand-tuned CPG) and, with ``residual``
    and where a per-gait policy is shipped, ``residual`` (pinned to the env settings it was trained in)."""
    agents: dict[str, tuple[Agent, dict[str, Any]]] = {"cpg": (CPGBaseline(), {"gait": gait})}
    if not residual:
        return agents
    shipped = list_pretrained() if pretrained_root is None else list_pretrained(pretrained_root)
    if gait in shipped and gait != MULTI_GAIT:
        policy = load_pretrained(gait) if pretrained_root is None else load_pretrained(gait, pretrained_root)
        agent = as_agent(policy, "residual")
        agents["residual"] = (agent, {"gait": gait})
    return agents


def make_gallery(
    gaits: Sequence[str],
    out: str | Path,
    settings: ClipSettings,
    residual: bool = False,
    pretrained_root: str | Path | None = None,
) -> list[Path]:
    """Write ``out/<gait>_<agent>.gif`` for every gait and each of its :func:`gallery_agents`; the paths."""
    paths = []
    for gait in gaits:
        for name, (agent, env_kwargs) in gallery_agents(gait, residual, pretrained_root).items():
            started = time.perf_counter()
            frames, fps = clip_frames(agent, env_kwargs, settings)
            path = write_gif(frames, fps, Path(out) / f"{gait}_{name}.gif")
            took = time.perf_counter() - started
            print(
                f"{path} ({len(frames)} frames, {path.stat().st_size / 1024:.0f} kB, {took:.1f} s)",
                flush=True,
            )
            paths.append(path)
    return paths


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line."""
    defaults = ClipSettings()
    parser = argparse.ArgumentParser(
        prog=" ".join(invoked_as(["python", "-m", "agents.analysis.gallery"])),
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--gaits", nargs="+", choices=gait_names(), default=list(gait_names()), metavar="GAIT",
        help="gaits to film (default: all)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"folder of the clips (default {DEFAULT_OUT})"
    )
    parser.add_argument(
        "--seed", type=int, default=defaults.seed, help=f"reset seed (default {defaults.seed})"
    )
    parser.add_argument(
        "--start-s",
        type=float,
        default=defaults.start_s,
        help=f"first frame's time (default {defaults.start_s:g} s)",
    )
    parser.add_argument(
        "--seconds",
        type=float,
        default=defaults.seconds,
        help=f"clip length (default {defaults.seconds:g} s)",
    )
    parser.add_argument(
        "--width", type=int, default=defaults.width, help=f"pixels (default {defaults.width})"
    )
    parser.add_argument(
        "--height", type=int, default=defaults.height, help=f"pixels (default {defaults.height})"
    )
    parser.add_argument(
        "--every", type=int, default=defaults.every,
        help=f"keep every N-th control step (default {defaults.every}: 12.5 fps at 50 Hz)",
    )  # fmt: skip
    parser.add_argument(
        "--residual", action="store_true",
        help="also film each gait's shipped residual policy, <gait>_residual.gif (not in the committed "
        "gallery, which keeps its size down with the CPG's clips and the residual's footfall diagrams)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    try:
        args.settings = ClipSettings(
            seed=args.seed, start_s=args.start_s, seconds=args.seconds, width=args.width, height=args.height,
            every=args.every,
        )  # fmt: skip
    except ValueError as error:
        parser.error(str(error))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Film every chosen gait for the gallery; returns the exit code."""
    args = parse_args(argv)
    make_gallery(args.gaits, args.out, args.settings, residual=args.residual)
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "DEFAULT_OUT",
    "ClipSettings",
    "clip_frames",
    "gallery_agents",
    "main",
    "make_gallery",
    "parse_args",
    "write_gif",
]
