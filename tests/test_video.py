"""Videos: the robot with its live footfall diagram beside it."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest

from agents.analysis.baselines import CPGBaseline
from cpg_env.lab.rollout import make_env, rollout
from cpg_env.viz.footfall_panel import STANCE_RGB, FootfallPanel
from cpg_env.viz.video import record_video


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "trot.mp4"
    record_video(CPGBaseline(), {"gait": "trot", "time_limit_s": 1.0}, path, width=160, height=120)
    with imageio.get_reader(path, "ffmpeg") as reader:
        return [np.asarray(frame) for frame in reader]


def test_the_clip_has_a_frame_every_second_step_robot_and_diagram_side_by_side(clip):
    assert len(clip) == 1 + 50 // 2  # the reset pose, then every other of 50 control steps
    assert clip[0].shape == (120, 160 + 160, 3)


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
            with imageio.get_reader(clip, "ffmpeg") as reader:
                frames = [np.asarray(frame) for frame in reader]
            assert len(frames) == 1 + 25 // 2  # 0.5 s: the reset pose, then every other of 25 steps
            assert frames[0].shape == (72, width, 3)
    assert str(tmp_path / "with" / "video_trot.mp4") in capsys.readouterr().out
    with pytest.raises(SystemExit) as usage:
        main(["--gaits", "no_such_gait"])
    assert usage.value.code == 2


def test_python_m_agents_video_films_a_shipped_policy(tmp_path):
    from agents.analysis.video import main

    argv = ["--episode-s", "0.5", "--width", "64", "--height", "48", "--out", str(tmp_path)]
    assert main(["--pretrained", "trot", *argv]) == 0
    with imageio.get_reader(tmp_path / "video_pretrained_trot.mp4", "ffmpeg") as reader:
        assert np.asarray(reader.get_data(0)).shape == (48, 64 + 64, 3)
    assert main(["--pretrained", "no_such_policy", *argv]) == 2


def test_a_clip_wider_than_the_mjcf_offscreen_buffer_is_recorded(tmp_path):
    path = record_video(
        CPGBaseline(),
        {"gait": "trot", "time_limit_s": 0.2},
        tmp_path / "wide.mp4",
        width=800,
        height=64,
        diagram=False,
    )  # ghostdog.xml's offscreen buffer is 640 x 480: the env grows it to the frame
    with imageio.get_reader(path, "ffmpeg") as reader:
        frames = [np.asarray(frame) for frame in reader]
    assert len(frames) == 1 + 10 // 2 and frames[0].shape == (64, 800, 3) and frames[-1].std() > 0
