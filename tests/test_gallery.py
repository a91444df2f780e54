"""The docs' gallery clips (agents/analysis/gallery.py): the seconds asked for, at the env's frame
grid, written as a GIF that loops and plays in real time."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.analysis.gallery import ClipSettings, clip_frames, gallery_agents, parse_args, write_gif
from cpg_env.lab.baselines import CPGBaseline

REPO = Path(__file__).resolve().parents[1]
TINY = ClipSettings(start_s=0.4, seconds=0.32, width=48, height=36, every=4)


def test_a_clip_holds_the_asked_seconds_at_the_control_steps_frame_grid():
    frames, fps = clip_frames(CPGBaseline(), {"gait": "trot"}, TINY)
    # 20 ms steps, every 4th: frames at 0.40, 0.48, 0.56 and 0.64 s (0.72 is past the end)
    assert fps == pytest.approx(12.5)
    assert len(frames) == 4
    assert all(frame.shape == (36, 48, 3) and frame.dtype == np.uint8 for frame in frames)
    assert not np.array_equal(frames[0], frames[-1]), "the robot moved between the first and last frame"


def test_a_clip_is_the_same_episode_on_the_same_seed():
    first, _ = clip_frames(CPGBaseline(), {"gait": "pace"}, TINY)
    again, _ = clip_frames(CPGBaseline(), {"gait": "pace"}, TINY)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))


def test_a_clip_past_a_fall_is_refused_naming_the_gait_and_seed():
    # hips at full offsets throw the robot over long before 20 s
    from cpg_env.core.mapping import HipMapping

    falling = HipMapping(front_offset_rad=1.4, front_scale_rad=0.1, hind_offset_rad=-1.4, hind_scale_rad=0.1)
    with pytest.raises(
        RuntimeError, match=r"the trot episode \(seed 2000\) ended at .* before the clip's end at 20 s"
    ):
        clip_frames(
            CPGBaseline(),
            {"gait": "trot", "mapping": falling},
            ClipSettings(start_s=19.0, seconds=1.0, width=8, height=8),
        )


def test_write_gif_loops_forever_at_the_clips_frame_rate(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (12, 16, 3), dtype=np.uint8) for _ in range(5)]
    path = write_gif(frames, 12.5, tmp_path / "clip.gif", colors=16)
    with Image.open(path) as image:
        assert image.n_frames == 5
        assert image.size == (16, 12)
        assert image.info["loop"] == 0
        assert image.info["duration"] == 80


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"width": 0}, r"ClipSettings.width must be >= 1, got 0"),
        ({"every": 0}, r"ClipSettings.every must be >= 1, got 0"),
        ({"seconds": 0.0}, r"ClipSettings.seconds must be > 0, got 0.0"),
        ({"start_s": -1.0}, r"ClipSettings.start_s must be >= 0, got -1.0"),
        ({"seed": -3}, r"ClipSettings.seed must be >= 0, got -3"),
    ],
)
def test_bad_clip_settings_are_refused_naming_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ClipSettings(**kwargs)


def test_write_gif_refuses_no_frames_and_a_palette_a_gif_cannot_hold(tmp_path):
    with pytest.raises(ValueError, match=r"no frames to write to .*empty.gif"):
        write_gif([], 12.5, tmp_path / "empty.gif")
    frame = np.zeros((4, 4, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match=r"colors must be in 2..256 \(a GIF palette\), got 300"):
        write_gif([frame], 12.5, tmp_path / "big.gif", colors=300)
    with pytest.raises(ValueError, match=r"fps must be > 0, got 0"):
        write_gif([frame], 0, tmp_path / "still.gif")


def test_the_residual_is_filmed_only_where_a_policy_is_shipped():
    assert list(gallery_agents("trot")) == ["cpg"]
    assert list(gallery_agents("trot", residual=True)) == ["cpg", "residual"]
    assert list(gallery_agents("bound", residual=True)) == ["cpg"]  # no bound policy ships


def test_the_command_line_refuses_bad_settings_with_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        parse_args(["--width", "0"])
    assert exit_info.value.code == 2
    assert "ClipSettings.width must be >= 1, got 0" in capsys.readouterr().err
    assert parse_args(["--gaits", "pace", "--seconds", "2"]).settings == ClipSettings(seconds=2.0)


def test_the_script_writes_a_clip(tmp_path):
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "make_gallery.py"), "--gaits", "pronk", "--out", str(tmp_path),
         "--start-s", "0.2", "--seconds", "0.2", "--width", "32", "--height", "24"],
        capture_output=True, text=True, timeout=300, env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "pronk_cpg.gif").is_file()
    assert "pronk_cpg.gif (2 frames" in done.stdout
