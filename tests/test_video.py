"""Videos: the robot with its live footfall diagram beside it."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest

from agents.baselines import CPGBaseline
from cpg_env.footfall_panel import STANCE_RGB, FootfallPanel
from cpg_env.rollout import make_env, rollout
from cpg_env.video import record_video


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
