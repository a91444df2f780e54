"""Terrain as an env setting, checked against the physics: the tilted floor's contact normals, the
heightfield's surface where MuJoCo casts a ray, the robot standing on the ground at reset, and the
flat floor untouched when terrain is off."""

from __future__ import annotations

import math
import pickle

import mujoco
import numpy as np
import pytest
from gymnasium.utils import seeding

from cpg_env.core.env import CPGQuadEnv
from cpg_env.core.robot import ASSETS_DIR, FLOOR_GEOM, load_model
from cpg_env.core.terrain import (
    FIELD_HALF_RANGE_M,
    STEPS_START_M,
    TERRAIN_GEOM,
    TerrainSettings,
    build_terrain_model,
    floor_mesh,
    generate_heights,
)
from cpg_env.core.vector_env import CPGQuadVectorEnv

DOWN = np.array([0.0, 0.0, -1.0])
STAND_DEPTH_M = -1.7906219828354997e-05
"""How deep the stand keyframe's feet are in the MJCF's own floor (its contacts' dist)."""


def ray_ground_height(env: CPGQuadEnv, x: float, y: float) -> float:
    """Where a ray cast straight down meets the episode's ground (MuJoCo's own surface)."""
    model, data, ground = env.model, env.data, env.terrain.ground_geom
    start = np.array([x, y, 5.0])
    if model.geom_type[ground] == mujoco.mjtGeom.mjGEOM_HFIELD:
        distance = mujoco.mj_rayHfield(model, data, ground, start, DOWN)
    else:
        distance = mujoco.mju_rayGeom(
            data.geom_xpos[ground],
            data.geom_xmat[ground],
            model.geom_size[ground],
            start,
            DOWN,
            model.geom_type[ground],
        )
    assert distance >= 0, f"the ray at ({x}, {y}) missed the ground"
    return start[2] - distance


def floor_contact_normals(env: CPGQuadEnv) -> np.ndarray:
    """Unit normals of the floor's contacts, pointing up out of the floor, (n, 3)."""
    normals = []
    floor = env.terrain.ground_geom
    for i in range(env.data.ncon):
        contact = env.data.contact[i]
        if floor in contact.geom:
            normal = contact.frame[:3].copy()  # from geom1 to geom2
            normals.append(normal if contact.geom[0] == floor else -normal)
    return np.array(normals)


# --- the physics ------------------------------------------------------------------------


@pytest.mark.parametrize("slope_deg", [7.0, -12.0])
def test_tilted_floor_contact_normals_have_the_asked_angle(slope_deg):
    env = CPGQuadEnv(terrain={"kind": "slope", "slope_deg": slope_deg})
    env.reset(seed=0)
    normals = []
    for _ in range(10):
        env.step(np.zeros(8))
        normals.extend(floor_contact_normals(env))
    normals = np.array(normals)
    assert len(normals) >= 4
    angle = math.radians(slope_deg)
    # uphill along +x: the floor's normal leans back, to -x, by the slope's angle
    expected = np.array([-math.sin(angle), 0.0, math.cos(angle)])
    np.testing.assert_allclose(normals, np.broadcast_to(expected, normals.shape), atol=1e-9)
    # and the ground under the torso is where a ray finds it
    x, y = env.robot.body_xy()
    assert env.terrain.ground_height(x, y) == pytest.approx(ray_ground_height(env, x, y), abs=1e-12)
    assert env.terrain.ground_height(x, y) == pytest.approx(x * math.tan(angle), abs=1e-12)


def test_heightfield_surface_is_what_the_generator_made():
    env = CPGQuadEnv(terrain={"kind": "rough", "roughness_m": 0.03, "cell_m": 0.1})
    _, info = env.reset(seed=4)
    terrain = env.terrain
    generated = generate_heights(
        terrain.episode, terrain.xs, terrain.ys, np.random.default_rng(info["terrain_seed"])
    )
    assert np.ptp(generated) > 0.05 and np.abs(generated).max() <= 0.03
    rng = np.random.default_rng(0)
    # at the grid's vertices MuJoCo's surface is the generator's heights (stored as float32)
    rows, cols = rng.integers(1, terrain.nrow - 1, 50), rng.integers(1, terrain.ncol - 1, 50)
    at_vertices = [
        ray_ground_height(env, terrain.xs[c], terrain.ys[r]) for r, c in zip(rows, cols, strict=True)
    ]
    np.testing.assert_allclose(at_vertices, generated[rows, cols], atol=2 * FIELD_HALF_RANGE_M * 2**-23)
    # between them, the height the env subtracts from the torso's is MuJoCo's triangulated surface
    xs, ys = rng.uniform(-2.0, 8.0, 200), rng.uniform(-2.0, 2.0, 200)
    rays = [ray_ground_height(env, x, y) for x, y in zip(xs, ys, strict=True)]
    np.testing.assert_allclose(terrain.ground_heights(xs, ys), rays, atol=1e-9)


def test_steps_rise_by_the_step_height_each_tread():
    env = CPGQuadEnv(terrain={"kind": "steps", "step_height_m": 0.04, "step_length_m": 0.5})
    env.reset(seed=0)
    # mid-tread of the flat start, then of treads 1, 2 and 3
    xs = [0.0, STEPS_START_M + 0.25, STEPS_START_M + 0.75, STEPS_START_M + 1.25]
    heights = [ray_ground_height(env, x, 0.3) for x in xs]
    np.testing.assert_allclose(heights, [0.0, 0.04, 0.08, 0.12], atol=1e-6)


@pytest.mark.parametrize(
    "terrain",
    [
        {"kind": "rough", "roughness_m": 0.04},
        {"kind": "steps", "step_height_m": -0.05},
        {"kind": "slope", "slope_deg": 10},
    ],
)
def test_robot_starts_standing_on_the_ground(terrain):
    env = CPGQuadEnv(terrain=terrain, reset_noise_scale=0.0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        model, data = env.model, env.data
        deepest = min((data.contact[i].dist for i in range(data.ncon)), default=0.0)
        # on a slope the stand pose turns with the floor: its feet as deep as on the MJCF's own
        # floor (the keyframe's 18 um); on the heightfield none in it
        assert deepest >= (STAND_DEPTH_M - 1e-12 if terrain["kind"] == "slope" else 0.0)
        assert not env.robot.body_touches_floor()
        if terrain["kind"] != "slope":
            # just clear: a millimetre lower and a foot is in the ground
            data.qpos[2] -= 1e-3
            mujoco.mj_forward(model, data)
            assert data.ncon > 0 and min(data.contact[i].dist for i in range(data.ncon)) < 0.0
        # and a few steps later it is still up, on its feet
        env.reset(seed=seed)
        for _ in range(25):
            obs, _, terminated, _, info = env.step(np.zeros(8))
            assert not terminated, info["termination_reason"]
        assert obs[9] > 0.2


def test_stand_depth_is_the_packaged_floors():
    env = CPGQuadEnv(reset_noise_scale=0.0)
    env.reset(seed=0)
    assert [env.data.contact[i].dist for i in range(env.data.ncon)] == pytest.approx(
        [STAND_DEPTH_M] * 4, abs=1e-15
    )


def test_torso_height_is_taken_above_the_ground_under_it():
    env = CPGQuadEnv(terrain={"kind": "slope", "slope_deg": 10})
    obs, _ = env.reset(seed=0)
    for _ in range(150):
        obs, *_ = env.step(np.zeros(8))
    x, y, z = env.robot.body_position()
    assert obs[9] == pytest.approx(z - ray_ground_height(env, x, y), abs=1e-6)  # float32 row
    assert x > 0.5 and z - obs[9] > 0.08  # not world z: the robot has climbed


def test_a_body_on_rough_ground_is_seen_by_the_sensors_and_the_contact_list():
    env = CPGQuadEnv(terrain={"kind": "rough", "roughness_m": 0.04})
    env.reset(seed=0)
    assert not env.robot.body_touches_floor() and not env.robot.body_touches_floor_by_contacts()
    env.data.qpos[2] -= 0.26  # the belly into the heightfield (the stand's is 0.25 m up)
    mujoco.mj_forward(env.model, env.data)
    assert env.robot.body_touches_floor() and env.robot.body_touches_floor_by_contacts()
    assert {env.data.contact[i].geom[0] for i in range(env.data.ncon)} == {env.terrain.geom}


def test_a_pickled_terrain_env_steps_on_the_same_ground():
    env = CPGQuadEnv(terrain={"kind": "rough", "roughness_m": 0.03})
    env.reset(seed=5)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.terrain.model is copy.model
    for _ in range(20):
        np.testing.assert_array_equal(env.step(np.zeros(8))[0], copy.step(np.zeros(8))[0])


# --- per episode, seeds and the info ----------------------------------------------------


def test_same_seed_same_ground_and_different_seeds_different():
    first = CPGQuadEnv(terrain={"kind": "rough"})
    second = CPGQuadEnv(terrain={"kind": "rough"})
    _, info_a = first.reset(seed=11)
    _, info_b = second.reset(seed=11)
    assert info_a["terrain_seed"] == info_b["terrain_seed"]
    np.testing.assert_array_equal(first.terrain.heights, second.terrain.heights)
    np.testing.assert_array_equal(first.model.hfield_data, second.model.hfield_data)
    _, info_c = second.reset(seed=12)
    assert info_c["terrain_seed"] != info_a["terrain_seed"]
    assert not np.array_equal(first.terrain.heights, second.terrain.heights)
    second.reset()  # an unseeded reset goes on from the last: a new ground again
    assert not np.array_equal(first.terrain.heights, second.terrain.heights)


def test_reset_option_changes_the_episodes_terrain_and_info_reports_it():
    env = CPGQuadEnv(terrain={"kind": "slope", "slope_deg": 5})
    _, info = env.reset(seed=0)
    assert (info["terrain"], info["terrain_slope_deg"], info["terrain_roughness_m"]) == ("slope", 5.0, 0.0)
    _, info = env.reset(seed=0, options={"terrain": {"kind": "rough", "roughness_m": 0.02}})
    assert (info["terrain"], info["terrain_slope_deg"], info["terrain_roughness_m"]) == ("rough", 0.0, 0.02)
    assert 0.03 < np.ptp(env.terrain.heights) <= 0.04
    np.testing.assert_array_equal(env.model.geom_quat[env.terrain.geom], [1.0, 0.0, 0.0, 0.0])
    _, step_info = env.step(np.zeros(8))[3:]
    assert step_info["terrain"] == "rough" and step_info["terrain_seed"] == info["terrain_seed"]
    _, info = env.reset(seed=0)  # no option: the env's own terrain again
    assert info["terrain"] == "slope" and not np.any(env.terrain.heights)


def test_terrain_off_is_the_packaged_model_and_draws_nothing():
    env = CPGQuadEnv(reset_noise_scale=0.0)
    packaged = load_model()
    assert env.terrain is None and env.model.nhfield == 0
    floor = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
    assert env.model.geom_type[floor] == packaged.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
    _, info = env.reset(seed=3)
    assert not any(key.startswith("terrain") for key in info)
    fresh, _ = seeding.np_random(3)
    assert env.np_random.bit_generator.state == fresh.bit_generator.state  # nothing was drawn
    # with terrain on, the episode's ground seed is drawn from np_random
    on = CPGQuadEnv(terrain={"kind": "flat"}, reset_noise_scale=0.0)
    _, info = on.reset(seed=3)
    assert info["terrain_seed"] == seeding.np_random(3)[0].integers(2**63 - 1)


def test_terrain_off_rolls_out_bit_identically_to_an_env_without_the_setting():
    rollouts = []
    for settings in ({}, {"terrain": None}):
        env = CPGQuadEnv(**settings)
        obs, _ = env.reset(seed=7)
        observations = [obs]
        for k in range(60):
            obs, reward, *_ = env.step(np.full(8, 0.3 * math.sin(k)))
            observations.append(obs)
        rollouts.append((np.array(observations), env.state_vector()))
    np.testing.assert_array_equal(rollouts[0][0], rollouts[1][0])
    np.testing.assert_array_equal(rollouts[0][1], rollouts[1][1])


def test_flat_terrain_is_the_mjcf_floor_bit_for_bit_but_for_the_draws():
    rollouts = []
    # the terrain env draws its seed before the reset noise, so without noise the draws cannot differ
    for terrain in (None, {"kind": "flat"}, {"kind": "slope", "slope_deg": 0.0}):
        env = CPGQuadEnv(terrain=terrain, reset_noise_scale=0.0)
        observations = [env.reset(seed=3)[0]]
        for k in range(100):
            observations.append(env.step(np.full(8, 0.2 * math.sin(k)))[0])
        rollouts.append(np.array(observations))
    np.testing.assert_array_equal(rollouts[0], rollouts[1])
    np.testing.assert_array_equal(rollouts[0], rollouts[2])


# --- what is refused --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"kind": "hills"}, r"terrain kind must be one of \('flat', 'slope', 'rough', 'steps'\), got 'hills'"),
        ({"kind": "slope", "slope_deg": 30}, r"terrain slope_deg must lie in \[-20, 20\] deg, got 30"),
        ({"kind": "slope", "slope_deg": math.nan}, r"slope_deg must lie in \[-20, 20\] deg, got nan"),
        ({"kind": "slope", "slope_deg": "steep"}, r"slope_deg must be a finite number in \[-20, 20\] deg, got str"),
        ({"kind": "rough", "roughness_m": -0.01}, r"roughness_m must lie in \[0, 0.1\] m, got -0.01"),
        ({"kind": "rough", "cell_m": 0.001}, r"cell_m must lie in \[0.02, 0.5\] m, got 0.001"),
        ({"kind": "steps", "step_height_m": 0.2}, r"step_height_m must lie in \[-0.1, 0.1\] m, got 0.2"),
        ({"kind": "steps", "step_length_m": 0.15, "cell_m": 0.1}, r"step_length_m=0.15 must span at least two cells"),
        ({"kind": "slope", "roughness_m": 0.03}, r"kind 'slope' does not use roughness_m=0.03; it uses \['cell_m', 'slope_deg'\]"),
    ],
)  # fmt: skip
def test_bad_terrain_settings_are_refused_naming_the_value_and_range(settings, match):
    with pytest.raises(ValueError, match=match):
        TerrainSettings(**settings)
    with pytest.raises(ValueError, match=match):
        CPGQuadEnv(terrain=settings)  # as a config's mapping too


def test_unknown_terrain_keys_and_types_are_refused():
    with pytest.raises(
        ValueError, match=r"terrain: unknown keys \['angle'\]; valid keys are \['kind', 'slope_deg'"
    ):
        CPGQuadEnv(terrain={"kind": "slope", "angle": 5})
    with pytest.raises(
        ValueError, match=r"terrain must be a TerrainSettings, a mapping of its fields .* got 'rough'"
    ):
        CPGQuadEnv(terrain="rough")


def test_terrain_option_on_an_env_without_terrain_is_refused():
    env = CPGQuadEnv()
    with pytest.raises(
        ValueError,
        match=r"reset option 'terrain'=.* needs an env made with terrain \(this one has terrain=None",
    ):
        env.reset(seed=0, options={"terrain": {"kind": "slope", "slope_deg": 5}})


def test_another_grid_per_episode_is_refused_as_needing_a_new_env():
    env = CPGQuadEnv(terrain={"kind": "rough", "cell_m": 0.2})
    env.reset(seed=0, options={"terrain": {"kind": "rough"}})  # the env's grid is kept when left out
    assert env.terrain.episode.cell_m == 0.2
    with pytest.raises(
        ValueError, match=r"cell_m=0.1 is not this env's heightfield grid \(cell_m=0.2 m.*make a new env"
    ):
        env.reset(seed=0, options={"terrain": TerrainSettings("rough")})
    with pytest.raises(ValueError, match=r"reset option 'terrain': unknown keys \['height'\]"):
        env.reset(seed=0, options={"terrain": {"kind": "steps", "height": 0.1}})


def test_native_vector_env_gives_the_single_envs_error_for_terrain_on_the_mjcf_floor():
    vector = CPGQuadVectorEnv(1)
    with pytest.raises(ValueError, match=r"reset option 'terrain'=.* needs an env made with terrain"):
        vector.reset(seed=0, options={"terrain": {"kind": "rough"}})


# --- what shows it ----------------------------------------------------------------------


def test_renderer_shows_each_episodes_ground():
    settings = {"terrain": {"kind": "flat"}, "render_mode": "rgb_array", "width": 96, "height": 72}
    env = CPGQuadEnv(**settings)
    env.reset(seed=0)
    flat = env.render()  # the renderer is made now, with the flat field
    rough = {"terrain": {"kind": "rough", "roughness_m": 0.05}}
    env.reset(seed=1, options=rough)
    shown = env.render()
    # a renderer made after the rough ground was written draws it from the model: the same frame
    fresh = CPGQuadEnv(**settings)
    fresh.reset(seed=1, options=rough)
    np.testing.assert_array_equal(shown, fresh.render())
    assert np.abs(shown.astype(int) - flat.astype(int)).mean() > 1.0


def test_floor_mesh_is_the_fields_surface_in_the_world():
    env = CPGQuadEnv(terrain={"kind": "rough", "roughness_m": 0.03})
    env.reset(seed=2)
    vertices, triangles = floor_mesh(env.model, env.data, (-1.0, 1.0), (-0.5, 0.5))
    assert triangles.max() < len(vertices)
    np.testing.assert_allclose(
        vertices[:, 2], env.terrain.ground_heights(vertices[:, 0], vertices[:, 1]), atol=1e-12
    )
    env.reset(seed=2, options={"terrain": {"kind": "slope", "slope_deg": 8}})
    vertices, _ = floor_mesh(env.model, env.data, (-1.0, 1.0), (-0.5, 0.5))
    np.testing.assert_allclose(vertices[:, 2], vertices[:, 0] * math.tan(math.radians(8)), atol=1e-12)
    assert floor_mesh(load_model(), mujoco.MjData(load_model()), (-1, 1), (-1, 1)) is None  # a plane


def test_rerun_logs_the_terrain_as_a_mesh(tmp_path):
    pytest.importorskip("rerun")
    from cpg_env.lab.baselines import ZeroResidual
    from cpg_env.lab.rollout import make_env, rollout
    from cpg_env.viz.rerun_log import RerunRecorder, read_rrd

    path = tmp_path / "terrain.rrd"
    env = make_env(
        ZeroResidual(name="cpg"), {"time_limit_s": 0.5, "terrain": {"kind": "rough", "roughness_m": 0.03}}
    )
    with RerunRecorder(path) as recorder:
        rollout(env, ZeroResidual(name="cpg"), seed=0, recorder=recorder)
    floor = read_rrd(path)["/cpg/trot/seed0/world/floor"]
    vertices = np.array(floor["Mesh3D:vertex_positions"][0])
    assert len(vertices) > 100 and floor["Mesh3D:triangle_indices"]
    ground = env.unwrapped.terrain.ground_heights(vertices[:, 0], vertices[:, 1])
    np.testing.assert_allclose(vertices[:, 2], ground, atol=1e-6)  # stored as float32
    assert np.ptp(vertices[:, 2]) > 0.03


def test_terrain_model_is_the_packaged_one_plus_the_heightfield():
    packaged, terrain = load_model(), build_terrain_model("ghostdog.xml", 0.1)

    def names(model, obj, count):
        return [mujoco.mj_id2name(model, obj, i) for i in range(getattr(model, count))]

    geom, body = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY
    assert names(terrain, geom, "ngeom") == ["floor", TERRAIN_GEOM, *names(packaged, geom, "ngeom")[1:]]
    assert names(terrain, body, "nbody") == names(packaged, body, "nbody")
    assert (terrain.nq, terrain.nu, terrain.nsensor) == (packaged.nq, packaged.nu, packaged.nsensor)
    assert terrain.nhfield == 1 and terrain.hfield_ncol[0] == 401 and terrain.hfield_nrow[0] == 401


def test_a_floor_plane_off_the_origin_is_refused(tmp_path):
    packaged = (ASSETS_DIR / "ghostdog.xml").read_text()
    moved = packaged.replace(
        '<geom name="floor" type="plane"', '<geom name="floor" type="plane" pos="0 0 0.1"'
    )
    assert moved != packaged
    (tmp_path / "moved.xml").write_text(moved)
    with pytest.raises(ValueError, match=r"the 'floor' geom must be a level plane through the origin"):
        CPGQuadEnv(xml_file=tmp_path / "moved.xml", terrain={"kind": "slope", "slope_deg": 5})
