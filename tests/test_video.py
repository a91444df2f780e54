"""Videos: the robot with its live footfall diagram beside it."""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio.v2 as imageio
import imageio_ffmpeg
import numpy as np
import pytest

from agents.analysis.baselines import CPGBaseline
from cpg_env.lab.baselines import SineBaseline, agent_title
from cpg_env.lab.rollout import NamedAgent, make_env, rollout
from cpg_env.viz.footfall_panel import STANCE_RGB, FootfallPanel
from cpg_env.viz.video import frame_step, record_video


def frames_of(path: Path) -> list[np.ndarray]:
    with imageio.get_reader(path, "ffmpeg") as reader:
        return [np.asarray(frame) for frame in reader]


def fps_of(path: Path) -> float:
    """The frame rate the mp4 itself declares, read back by imageio (ffmpeg's probe)."""
    with imageio.get_reader(path, "ffmpeg") as reader:
        return float(reader.get_meta_data()["fps"])


def title_of(path: Path) -> str:
    """The mp4's title tag, read back by ffmpeg."""
    done = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path), "-f", "ffmetadata", "-"],
        capture_output=True,
        text=True,
        check=True,
    )
    (line,) = [line for line in done.stdout.splitlines() if line.startswith("title=")]
    return line.removeprefix("title=")


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "trot.mp4"
    record_video(CPGBaseline(), {"gait": "trot", "time_limit_s": 1.0}, path, width=160, height=120)
    with imageio.get_reader(path, "ffmpeg") as reader:
        return [np.asarray(frame) for frame in reader]


def test_the_clip_has_a_frame_every_control_step_robot_and_diagram_side_by_side(clip):
    assert len(clip) == 1 + 50  # the reset pose, then each of 50 control steps
    assert clip[0].shape == (120, 160 + 160, 3)


@pytest.mark.parametrize("control_dt_s", [0.02, 0.04])
def test_the_clip_plays_at_the_env_s_render_fps(tmp_path, control_dt_s):
    env = make_env(CPGBaseline(), {"control_dt": control_dt_s})
    render_fps = env.unwrapped.metadata["render_fps"]
    env.close()
    assert render_fps == round(1 / control_dt_s)
    path = record_video(
        CPGBaseline(),
        {"gait": "trot", "time_limit_s": 0.4, "control_dt": control_dt_s},
        tmp_path / "clip.mp4",
        width=64,
        height=48,
        diagram=False,
    )
    assert fps_of(path) == render_fps
    assert len(frames_of(path)) == 1 + round(0.4 / control_dt_s)  # one frame a step: real time


def test_fps_keeps_every_kth_step_and_a_rate_that_does_not_divide_is_refused(tmp_path):
    episode = {"gait": "trot", "time_limit_s": 0.4}
    path = record_video(
        CPGBaseline(), episode, tmp_path / "at10.mp4", fps=10, width=64, height=48, diagram=False
    )
    assert fps_of(path) == 10
    assert len(frames_of(path)) == 1 + 20 // 5  # 20 steps at 50 Hz, every fifth kept: still real time
    assert frame_step(50, None) == 1 and frame_step(50, 25) == 2 and frame_step(50, 50) == 1
    with pytest.raises(
        ValueError, match=r"fps 30 does not divide the env's render_fps 50.*50, 25, 10, 5, 2, 1"
    ):
        record_video(CPGBaseline(), episode, tmp_path / "at30.mp4", fps=30, diagram=False)
    assert not (tmp_path / "at30.mp4").exists()  # refused before any episode or file
    for bad in (0, -5, 2.5, True):
        with pytest.raises(ValueError, match="fps must be a whole number >= 1"):
            frame_step(50, bad)


def test_the_title_names_the_agent(tmp_path):
    episode = {"gait": "trot", "time_limit_s": 0.2}
    options = {"width": 64, "height": 48, "diagram": False}
    cpg = record_video(CPGBaseline(), episode, tmp_path / "cpg.mp4", seed=4, **options)
    sine = record_video(SineBaseline(), episode, tmp_path / "sine.mp4", **options)
    policy = NamedAgent(CPGBaseline(), "cpg_ramped", {"generator": "cpg_reset"})
    feedback = record_video(policy, episode, tmp_path / "feedback.mp4", **options)
    assert title_of(cpg) == "hand-tuned CPG (generator cpg): trot, seed 4"
    assert title_of(sine) == "sine table (generator sine): trot, seed 0"
    # a zero residual under another name is still the open-loop gait of the generator it ran
    assert title_of(feedback) == "hand-tuned CPG (generator cpg_reset): trot, seed 0"


class _Policy:
    """Not a baseline: any other agent is a trained policy, named by its name."""

    name = "ppo:some_run"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(8, dtype=np.float32), state


def test_a_policy_is_titled_by_its_name_in_the_file_and_the_diagram(tmp_path):
    assert agent_title(_Policy(), "cpg") == "trained policy ppo:some_run"
    assert agent_title(NamedAgent(_Policy(), "pretrained:trot"), "cpg") == "trained policy pretrained:trot"
    path = record_video(
        NamedAgent(_Policy(), "pretrained:trot", {"action_mode": "residual"}),
        {"gait": "trot", "time_limit_s": 0.2},
        tmp_path / "policy.mp4",
        width=160,
        height=120,
    )
    assert title_of(path) == "trained policy pretrained:trot: trot, seed 0"
    agent = CPGBaseline()
    env = make_env(agent, {"gait": "trot", "time_limit_s": 1.0})
    trace, extras = rollout(env, agent, seed=0)
    env.close()
    plain = FootfallPanel(trace, extras, 160, 120)
    titled = FootfallPanel(trace, extras, 160, 120, agent="trained policy pretrained:trot")
    assert titled._title(extras) == plain._title(extras)
    assert plain._title(extras).startswith(f"trot, {extras.frequency_hz:.2f} Hz: ")

    # the agent's line is drawn at the top, above the gait's line (which the plain panel has alone)
    def ink(panel: FootfallPanel, columns: slice = slice(None)) -> int:
        return int((panel.background[:6, columns].sum(axis=2) < 300).sum())

    assert ink(plain) == 0 and ink(titled) > 20
    # a long name is shrunk to the panel's width, not clipped: the edge columns stay blank
    long = FootfallPanel(trace, extras, 160, 120, agent="trained policy ppo:" + "x" * 120)
    assert ink(long) > 5 and ink(long, slice(0, 1)) == ink(long, slice(-1, None)) == 0


def test_the_diagram_half_is_drawn_and_moves(clip):
    diagram = [frame[:, 160:].astype(int) for frame in clip]
    for half in (diagram[0], diagram[-1]):
        assert half.std() > 20  # not a blank panel
        assert (half.sum(axis=2) < 150).mean() > 0.01  # dark pixels: text, axes and stance bars
    # the strip chart scrolls: later frames differ (stance bars and ticks), beyond codec noise
    assert np.abs(diagram[-1] - diagram[5]).mean() > 2
    assert np.abs(clip[-1][:, :160].astype(int) - clip[5][:, :160]).mean() > 1  # the robot moves too


def test_the_panel_paints_stance_left_of_the_cursor():
    agent = CPGBaseline()
    env = make_env(agent, {"gait": "trot", "time_limit_s": 2.0})
    trace, extras = rollout(env, agent, seed=0)
    env.close()
    panel = FootfallPanel(trace, extras, 320, 200)
    column = panel._column_of(0.0) - 3  # just left of the cursor ("now")
    back = -int(np.rint(panel._column_rel_s[column - panel._columns[0]] / panel.dt))  # samples before now
    assert 0 < back < 5
    checked = 0
    for sample in range(60, 100, 3):
        image = panel.draw(sample)
        assert image.shape == (200, 320, 3) and image.dtype == np.uint8
        for leg in range(4):
            r0, r1 = panel._stance_rows[leg]
            pixel = tuple(int(v) for v in image[(r0 + r1) // 2, column])
            # black where that sample was in (debounced) stance, white or grey where it was not
            assert (pixel == STANCE_RGB) == bool(panel.stance[sample - back, leg])
            checked += bool(panel.stance[sample - back, leg])
    assert checked > 5
    assert all(len(due) > 0 for due in panel.targets)  # the table's touchdowns are drawn


def test_python_m_cpg_env_video_writes_one_clip_per_gait(tmp_path, capsys):
    from cpg_env.viz.video import main

    argv = ["--gaits", "trot", "pace", "--episode-s", "0.5", "--width", "96", "--height", "72"]
    assert main([*argv, "--seed", "3", "--out", str(tmp_path / "with")]) == 0
    assert main([*argv, "--no-diagram", "--out", str(tmp_path / "without")]) == 0
    for folder, width in (("with", 96 + 96), ("without", 96)):
        assert sorted(p.name for p in (tmp_path / folder).iterdir()) == ["video_pace.mp4", "video_trot.mp4"]
        for clip in (tmp_path / folder).iterdir():
            frames = frames_of(clip)
            assert len(frames) == 1 + 25  # 0.5 s: the reset pose, then each of 25 steps
            assert frames[0].shape == (72, width, 3)
            assert fps_of(clip) == 50
    assert str(tmp_path / "with" / "video_trot.mp4") in capsys.readouterr().out
    assert main([*argv[:2], "--episode-s", "0.2", "--fps", "25", "--out", str(tmp_path / "at25")]) == 0
    assert fps_of(tmp_path / "at25" / "video_trot.mp4") == 25
    assert len(frames_of(tmp_path / "at25" / "video_trot.mp4")) == 1 + 10 // 2
    for bad in (["--gaits", "no_such_gait"], ["--fps", "30"], ["--fps", "0"]):
        with pytest.raises(SystemExit) as usage:
            main(bad)
        assert usage.value.code == 2
    assert "--fps 30 does not divide the env's render_fps 50" in capsys.readouterr().err


def test_python_m_agents_video_films_a_shipped_policy(tmp_path):
    from agents.analysis.video import main

    argv = ["--episode-s", "0.5", "--width", "64", "--height", "48", "--out", str(tmp_path)]
    assert main(["--pretrained", "trot", *argv]) == 0
    with imageio.get_reader(tmp_path / "video_pretrained_trot.mp4", "ffmpeg") as reader:
        assert np.asarray(reader.get_data(0)).shape == (48, 64 + 64, 3)
    assert title_of(tmp_path / "video_pretrained_trot.mp4") == "trained policy pretrained:trot: trot, seed 0"
    assert main(["--pretrained", "no_such_policy", *argv]) == 2
    assert main(["--run", str(tmp_path / "no_such_run"), *argv]) == 2


def test_a_clip_wider_than_the_mjcf_offscreen_buffer_is_recorded(tmp_path):
    path = record_video(
        CPGBaseline(),
        {"gait": "trot", "time_limit_s": 0.2},
        tmp_path / "wide.mp4",
        width=800,
        height=64,
        diagram=False,
    )  # ghostdog.xml's offscreen buffer is 640 x 480: the env grows it to the frame
    frames = frames_of(path)
    assert len(frames) == 1 + 10 and frames[0].shape == (64, 800, 3) and frames[-1].std() > 0
