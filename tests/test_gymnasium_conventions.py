"""CPGQuad-v0 against what code written for Gymnasium's MuJoCo envs expects of an env."""

import os
import pickle
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

import cpg_env
from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.robot import ASSETS_DIR, DEFAULT_XML

REPO = Path(__file__).resolve().parent.parent


def run_python(code: str, timeout_s: float = 120.0, gl: str = "egl") -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh, headless Python (MUJOCO_GL=``gl``) from the repository root; fail,
    not hang, past ``timeout_s``, killing its whole process group, forked workers too."""
    environ = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    process = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=REPO,
        env=environ | {"MUJOCO_GL": gl},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        out, err = process.communicate()
        pytest.fail(f"hung: no exit within {timeout_s:g} s\nstdout: {out}\nstderr: {err[-3000:]}")
    return subprocess.CompletedProcess(process.args, process.returncode, out, err)


def test_registration_has_a_time_limit_that_truncates_where_the_env_does():
    env = gym.make("CPGQuad-v0")
    assert env.spec.max_episode_steps == 1000
    wrapped = gym.wrappers.TimeAwareObservation(env)  # refused an env without max_episode_steps
    obs, _ = wrapped.reset(seed=0)
    assert obs.shape == (55,)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, info = wrapped.step(np.zeros(8))
        assert not terminated
        steps += 1
    assert steps == 1000 and info["t_s"] == pytest.approx(20.0)


def test_make_matches_the_time_limit_to_the_settings_and_render_fps_follows_dt():
    env = cpg_env.make(time_limit_s=2.0, control_dt=0.04)
    assert env.spec.max_episode_steps == 50
    base = env.unwrapped
    assert base.dt == 0.04 and base.frame_skip == 20 and base.metadata["render_fps"] == 25
    assert gym.make("CPGQuad-v0").unwrapped.metadata["render_fps"] == 50
    assert CPGQuadEnv.metadata["render_fps"] == 50  # the class's own is left alone


def test_init_state_state_vector_and_set_state():
    env = CPGQuadEnv(reset_noise_scale=0.0)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.data.qpos, env.init_qpos)
    np.testing.assert_array_equal(env.data.qvel, env.init_qvel)
    for _ in range(20):
        env.step(np.zeros(8))
    saved = env.state_vector()
    assert saved.shape == (env.model.nq + env.model.nv,)
    env.set_state(env.init_qpos, env.init_qvel)
    np.testing.assert_array_equal(env.state_vector(), np.concatenate([env.init_qpos, env.init_qvel]))
    nq = env.model.nq
    env.set_state(saved[:nq], saved[nq:])
    np.testing.assert_array_equal(env.state_vector(), saved)
    with pytest.raises(ValueError, match=rf"qpos of shape \({nq},\).*got \(3,\)"):
        env.set_state(np.zeros(3), saved[nq:])
    with pytest.raises(ValueError, match="finite"):
        env.set_state(np.full(nq, np.nan), saved[nq:])


def test_cameras_are_checked_at_construction_and_every_mode_renders():
    with pytest.raises(
        ValueError, match=r"camera_name 'trak' is not in the model; its cameras are \['track'"
    ):
        CPGQuadEnv(render_mode="rgb_array", camera_name="trak")
    with pytest.raises(ValueError, match=r"camera_id must be -1 \(free camera\) or in 0\.\."):
        CPGQuadEnv(camera_id=7)
    with pytest.raises(ValueError, match=r"default_camera_config: unknown keys \['zoom'\]"):
        CPGQuadEnv(camera_id=-1, default_camera_config={"zoom": 2})
    tracked = CPGQuadEnv(render_mode="rgb_array", width=64, height=48)
    assert tracked.camera_name == "track" and tracked.camera_id == 0
    tracked.reset(seed=0)
    frame = tracked.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    free = CPGQuadEnv(
        render_mode="rgb_array", width=64, height=48, camera_id=-1, default_camera_config={"distance": 3.0}
    )
    free.reset(seed=0)
    assert not np.array_equal(free.render(), frame)  # another viewpoint
    depth = CPGQuadEnv(render_mode="depth_array", width=64, height=48)
    depth.reset(seed=0)
    image = depth.render()
    assert image.shape == (48, 64) and image.dtype == np.float32
    assert 0.05 < float(image.min()) < float(image.max())  # metres from the camera, the floor farther
    both = CPGQuadEnv(render_mode="rgbd_tuple", width=64, height=48)
    both.reset(seed=0)
    rgb, rgbd_depth = both.render()  # the same frames as the two single modes, from one scene
    np.testing.assert_array_equal(rgb, frame)
    np.testing.assert_array_equal(rgbd_depth, image)
    for env in (tracked, free, depth, both):
        env.close()


def test_the_renderer_is_made_at_the_first_frame_and_again_after_close():
    env = CPGQuadEnv(render_mode="rgb_array", width=64, height=48)
    assert env._frames._renderer is None  # no GL context until a frame is asked for
    env.reset(seed=0)
    first = env.render()
    assert env._frames._renderer is not None
    env.close()
    assert env._frames._renderer is None
    np.testing.assert_array_equal(env.render(), first)  # a new context, the same frame
    env.close()


def test_async_vector_env_with_rgb_array_rendering_resets_steps_and_renders():
    # in a fresh process: a GL context this test process made earlier would hang the forked
    # workers whatever the env does (see the next test); fork is the case that hung before
    done = run_python(
        """
        import gymnasium as gym, numpy as np
        import cpg_env

        envs = gym.make_vec(
            "CPGQuad-v0", num_envs=2, vectorization_mode="async", render_mode="rgb_array",
            width=64, height=48, time_limit_s=0.5, vector_kwargs={"context": "fork"},
        )
        envs.reset(seed=0)
        for _ in range(3):
            obs, *_ = envs.step(np.zeros((2, 8)))
        frames = envs.render()
        envs.close()
        print(obs.shape, [(f.shape, f.dtype.name, bool(f.std() > 0)) for f in frames])
        """
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "(2, 54) [((48, 64, 3), 'uint8', True), ((48, 64, 3), 'uint8', True)]"


def test_a_render_forked_after_a_gl_context_warns_before_it_can_hang():
    done = run_python(
        """
        import multiprocessing, warnings
        from cpg_env.core.env import CPGQuadEnv

        CPGQuadEnv(render_mode="rgb_array", width=32, height=24).render()  # a GL context here

        def child(queue):
            warnings.simplefilter("error")  # the warning raises: stop before the GL call that hangs
            try:
                CPGQuadEnv(render_mode="rgb_array", width=32, height=24).render()
                queue.put("rendered")
            except UserWarning as warning:
                queue.put(str(warning))

        context = multiprocessing.get_context("fork")
        queue = context.Queue()
        worker = context.Process(target=child, args=(queue,))
        worker.start()
        print(queue.get(timeout=60))
        worker.join(10)
        """
    )
    assert done.returncode == 0, done.stderr
    assert "forked from process" in done.stdout and "after that one had made a GL context" in done.stdout
    assert "vector_kwargs={'context': 'spawn'}" in done.stdout


def test_frames_larger_than_the_mjcf_buffer_render_and_too_large_ones_say_so():
    env = CPGQuadEnv(render_mode="rgb_array", width=1280, height=720)  # the MJCF's buffer is 640 x 480
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (720, 1280, 3) and frame.std() > 0
    env.close()
    assert CPGQuadEnv().model.vis.global_.offwidth == 640  # only grown, and only for that env
    with pytest.raises(ValueError, match=r"width must be a whole number of pixels >= 1, got 64\.5"):
        CPGQuadEnv(width=64.5)
    with pytest.raises(ValueError, match=r"height must be a whole number of pixels >= 1, got 0"):
        CPGQuadEnv(height=0)
    huge = CPGQuadEnv(render_mode="rgb_array", width=100_000, height=8)  # past any GL's renderbuffer
    with pytest.raises(
        RuntimeError, match=r"could not make a 100000 x 8 offscreen framebuffer .*smaller width or height"
    ):
        huge.render()


def test_a_missing_gl_context_is_named_as_such_at_the_first_frame():
    done = run_python(  # GLFW with no display: no GL context can be made
        """
        from cpg_env.core.env import CPGQuadEnv

        env = CPGQuadEnv(render_mode="rgb_array", width=32, height=24)  # made: GL waits for a frame
        try:
            env.render()
        except RuntimeError as error:
            print(error)
        """,
        gl="glfw",
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("MuJoCo could not create a GL context for rendering")
    assert "set MUJOCO_GL=egl" in done.stdout


def test_default_camera_config_without_a_camera_places_the_free_camera():
    def frame(**camera):
        env = CPGQuadEnv(render_mode="rgb_array", width=64, height=48, **camera)
        env.reset(seed=0)
        return env, env.render()

    _, tracked = frame()
    env, placed = frame(default_camera_config={"distance": 3.0, "elevation": -30.0})
    assert env.camera_id == -1 and env.camera_name is None  # as Gymnasium's MujocoRenderer picks
    assert not np.array_equal(placed, tracked)
    _, free = frame(camera_id=-1, default_camera_config={"distance": 3.0, "elevation": -30.0})
    np.testing.assert_array_equal(placed, free)
    _, farther = frame(default_camera_config={"distance": 6.0, "elevation": -30.0})
    assert not np.array_equal(farther, placed)
    with pytest.raises(
        ValueError, match=r"places the free camera, but camera 'track' \(id 0\) is fixed in the MJCF"
    ):
        CPGQuadEnv(camera_name="track", default_camera_config={"distance": 3.0})
    with pytest.raises(ValueError, match=r"camera 'track' \(id 0\) is fixed in the MJCF"):
        CPGQuadEnv(camera_id=0, default_camera_config={"distance": 3.0})


def test_a_model_without_the_tracking_camera_renders_from_the_free_camera(tmp_path):
    xml = (ASSETS_DIR / DEFAULT_XML).read_text()
    camera = '<camera name="track"'
    assert xml.count(camera) == 1
    start = xml.index(camera)
    (tmp_path / "no_camera.xml").write_text(xml[:start] + xml[xml.index("/>", start) + 2 :])
    env = CPGQuadEnv(render_mode="rgb_array", width=64, height=48, xml_file=str(tmp_path / "no_camera.xml"))
    assert env.model.ncam == 0 and env.camera_id == -1 and env.camera_name is None  # as Gymnasium falls back
    env.reset(seed=0)
    assert env.render().std() > 0
    env.close()


def test_default_camera_config_values_are_checked_and_trackbodyid_follows_the_body():
    bad = {
        "distance": (0.0, r"\['distance'\] must be a finite number > 0, got 0\.0"),
        "azimuth": ("left", r"\['azimuth'\] must be a finite number of degrees, got 'left'"),
        "lookat": ((0, 0), r"\['lookat'\] must be 3 finite numbers \(x, y, z\), got \(0, 0\)"),
        "trackbodyid": (11, r"\['trackbodyid'\] must be a body id in 0\.\.10 \(or -1: none\), got 11"),
        "type": (mujoco.mjtCamera.mjCAMERA_FIXED, r"\['type'\] must be mujoco\.mjtCamera\.mjCAMERA_FREE"),
    }
    for key, (value, message) in bad.items():
        with pytest.raises(ValueError, match=message):
            CPGQuadEnv(default_camera_config={key: value})
    with pytest.raises(ValueError, match=r"a tracking camera \(type mjCAMERA_TRACKING\) needs a trackbodyid"):
        CPGQuadEnv(default_camera_config={"type": mujoco.mjtCamera.mjCAMERA_TRACKING})
    with pytest.raises(ValueError, match=r"a free camera \(type mjCAMERA_FREE\) follows no body"):
        CPGQuadEnv(default_camera_config={"type": mujoco.mjtCamera.mjCAMERA_FREE, "trackbodyid": 1})
    with pytest.raises(
        ValueError, match=r"default_camera_config must be a mapping .* got \[\('distance', 3\)\]"
    ):
        CPGQuadEnv(default_camera_config=[("distance", 3)])

    def depth_moves(config):
        """How far the depth image changes when the robot is carried 3 m along x."""
        env = CPGQuadEnv(render_mode="depth_array", width=64, height=48, default_camera_config=config)
        env.reset(seed=0)
        before = env.render()
        qpos = env.data.qpos.copy()
        qpos[0] += 3.0
        env.set_state(qpos, env.data.qvel)
        return float(np.abs(env.render() - before).mean())

    assert depth_moves({"distance": 2.0}) > 0.01  # the free camera stays where it was
    assert depth_moves({"distance": 2.0, "trackbodyid": 1}) < 1e-4  # it follows the torso (body 1)


def test_a_frame_skip_keyword_sets_control_dt_as_gymnasium_envs_take_it():
    default, skipped = CPGQuadEnv(), CPGQuadEnv(frame_skip=10)  # 10 steps of 2 ms: the default 20 ms
    assert skipped.config == default.config and skipped.frame_skip == 10
    default.reset(seed=1)
    skipped.reset(seed=1)
    for _ in range(5):
        a, b = default.step(np.full(8, 0.2)), skipped.step(np.full(8, 0.2))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
    env = gym.make("CPGQuad-v0", frame_skip=5)
    base = env.unwrapped
    assert (
        base.config.control_dt == base.dt == 0.01
        and base.frame_skip == 5
        and base.metadata["render_fps"] == 100
    )
    assert cpg_env.make(frame_skip=20, time_limit_s=2.0).spec.max_episode_steps == 50
    assert CPGQuadEnv(frame_skip=np.int64(4), control_dt=0.008).config.control_dt == 0.008  # they agree
    for bad in (0, -2, 2.5, 10.0, True, "5"):
        with pytest.raises(
            ValueError, match=rf"frame_skip must be a whole number of physics steps >= 1, got {bad!r}"
        ):
            CPGQuadEnv(frame_skip=bad)
    with pytest.raises(
        ValueError,
        match=r"frame_skip=5 is a control_dt of 0\.01 s \(physics timestep 0\.002 s\), but control_dt=0\.02",
    ):
        CPGQuadEnv(frame_skip=5, control_dt=0.02)
    with pytest.raises(ValueError, match=r"frame_skip=5 is a control_dt of 0\.01 s"):
        cpg_env.make(frame_skip=5, control_dt=0.02)


def test_a_rendering_env_pickles_and_the_copy_renders_the_same_frame():
    for camera in ({}, {"default_camera_config": {"distance": 3.0, "trackbodyid": 1}}):
        env = CPGQuadEnv(render_mode="rgbd_tuple", width=64, height=48, **camera)
        env.reset(seed=0)
        rgb, depth = env.render()
        clone = pickle.loads(pickle.dumps(env))  # GL contexts and MjvCameras are rebuilt, not pickled
        assert clone._frames._renderer is None
        again_rgb, again_depth = clone.render()
        np.testing.assert_array_equal(again_rgb, rgb)
        np.testing.assert_array_equal(again_depth, depth)
        for e in (env, clone):
            e.close()


def test_xml_file_is_looked_up_in_the_working_directory_first_then_in_the_assets(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(ASSETS_DIR / DEFAULT_XML, tmp_path / "my_dog.xml")
    assert CPGQuadEnv(xml_file="my_dog.xml").model.nq == CPGQuadEnv().model.nq
    CPGQuadEnv(xml_file=DEFAULT_XML)  # not here: the packaged one
    with pytest.raises(
        FileNotFoundError, match=r"MJCF file no_dog\.xml not found, neither as .*no_dog\.xml nor in"
    ):
        CPGQuadEnv(xml_file="no_dog.xml")


def test_env_spec_round_trips_through_json_and_makes_the_same_env():
    env = gym.make("CPGQuad-v0", gait="pace", reward_weights={"energy": 0.01, "gait": 0.5}, time_limit_s=1.0)
    text = env.spec.to_json()
    spec = EnvSpec.from_json(text)
    assert spec == env.spec and spec.max_episode_steps == 1000
    again = gym.make(spec)
    assert again.unwrapped.config == env.unwrapped.config
    assert again.unwrapped.config.reward_weights.energy == 0.01
    for e in (env, again):
        e.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(10):
        action = rng.uniform(-1, 1, 8)
        a, b = env.step(action), again.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
