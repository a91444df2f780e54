"""The ground an episode is walked on: flat, a slope, rough or steps, built into the model when an
env asks for terrain, and drawn afresh at each reset.

An env made with ``terrain=None`` (the default) keeps the packaged MJCF untouched, and draws
nothing for it. An env made with a :class:`TerrainSettings` gets the same MJCF with a heightfield
geom beside its floor plane (``mujoco.MjSpec``, at construction); every episode then makes one of
the two the ground, from its own settings and a seed drawn from the env's ``np_random``:

- ``flat``: the floor plane, level;
- ``slope``: the floor plane rotated about the world y axis through the origin by ``slope_deg``
  (uphill along +x, the walking direction): the floor itself is tilted, gravity stays vertical;
- ``rough``: the heightfield, every grid vertex an independent uniform height in
  [-roughness_m, roughness_m];
- ``steps``: the heightfield, a staircase along +x from :data:`STEPS_START_M`, each tread
  ``step_length_m`` long, each riser ``step_height_m`` high (negative: down), levelling off at
  :data:`FIELD_HALF_RANGE_M`. A heightfield has no vertical faces: each riser is a ramp one cell
  (``cell_m``) long.

What the model fixes, and so needs a new env: the grid (``cell_m``) and the field's extent. Kind,
slope, roughness and steps change per episode (``reset(options={"terrain": ...})``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np

from cpg_env.core.checks import dataclass_from, real_number
from cpg_env.core.ghostdog_model import FLOOR_GEOM, FOOT_RADIUS_M, load_model, resolve_xml

TerrainKind = Literal["flat", "slope", "rough", "steps"]
TERRAIN_KINDS: tuple[str, ...] = ("flat", "slope", "rough", "steps")
MAX_SLOPE_DEG = 20.0
"""Steepest slope taken, either way; the gaits lose their footing well before it."""
MAX_ROUGHNESS_M = 0.1
"""Largest roughness amplitude: 2.5 foot radii, past any gait's foot clearance."""
CELL_RANGE_M: tuple[float, float] = (0.02, 0.5)
"""Grid spacings taken: a foot (0.04 m radius) spans a few cells at the fine end."""
MAX_STEP_HEIGHT_M = 0.1
"""Highest riser, up or down."""
STEP_LENGTH_RANGE_M: tuple[float, float] = (0.1, 5.0)
"""Tread lengths taken (each must also span at least two cells)."""

FIELD_X_M: tuple[float, float] = (-20.0, 20.0)
"""The heightfield's reach along x (it ends at the first whole cell past the far end). The robot
starts at the origin, and the fastest open-loop gait (0.8 m/s) covers 16 m in a 20 s episode, in
whatever direction it drifts: a robot that leaves the field falls off its edge (on 5 m the
gaits that turned or walked backwards did, within 9 to 15 s)."""
FIELD_HALF_WIDTH_M = 20.0
"""The heightfield reaches this far either side of y = 0."""
FIELD_HALF_RANGE_M = 1.0
"""Heights lie in [-this, +this]: the heightfield's elevation range, fixed in the model."""
FIELD_BASE_M = 0.1
"""Thickness of the field's solid base below its lowest level."""
STEPS_START_M = 0.5
"""Where the staircase's first riser ends: ahead of the standing robot's front feet."""
TERRAIN_GEOM = "terrain"
"""The heightfield geom and its asset, beside the MJCF's floor plane."""
HEIGHTFIELD_KINDS: tuple[str, ...] = ("rough", "steps")
"""The kinds whose ground is the heightfield; flat and slope are the floor plane."""
HIDDEN_GROUP = 3
"""The geom group of the ground not in use: not drawn by MuJoCo's default visual options."""
SPAWN_CLEARANCE_M = 1e-4
"""Gap left under the foot that stands highest, so that no contact starts penetrated."""
_FOOTPRINT_STEPS = 17
"""Points across a foot's diameter where the spawn height checks the ground."""
_SPAWN_TRIES = 10
"""Lifts out of contacts MuJoCo still finds after the sampled spawn height, at most."""


@dataclass(frozen=True)
class TerrainSettings:
    """One episode's ground; each field is used by the kinds its docstring names, and a value
    other than the default in a field the kind does not use is refused (it would do nothing)."""

    kind: TerrainKind = "flat"
    """``flat``, ``slope``, ``rough`` or ``steps``."""
    slope_deg: float = 0.0
    """``slope``: the floor's tilt about y in degrees, + uphill along +x, in [-MAX_SLOPE_DEG, MAX_SLOPE_DEG]."""
    roughness_m: float = 0.02
    """``rough``: heights uniform in [-roughness_m, roughness_m], in [0, MAX_ROUGHNESS_M] m."""
    cell_m: float = 0.1
    """Every kind: the heightfield's grid spacing in m, in CELL_RANGE_M; compiled into the model,
    so an episode's must be the env's. The default is legged_gym's (its ``horizontal_scale``), and
    wider than a foot (0.08 m): on 0.05 m cells a foot sits between the vertices' peaks, and the
    open-loop trot, whose hind feet slide forward in swing, stalled on 1 cm roughness there while
    it kept its flat speed on 0.1 m cells."""
    step_height_m: float = 0.03
    """``steps``: each riser's height in m (negative: a staircase down), |h| <= MAX_STEP_HEIGHT_M."""
    step_length_m: float = 0.4
    """``steps``: each tread's length along x in m, in STEP_LENGTH_RANGE_M and >= 2 cells."""

    def __post_init__(self) -> None:
        if self.kind not in TERRAIN_KINDS:
            raise ValueError(f"terrain kind must be one of {TERRAIN_KINDS}, got {self.kind!r}")
        self._set("slope_deg", _in_range("slope_deg", self.slope_deg, -MAX_SLOPE_DEG, MAX_SLOPE_DEG, "deg"))
        self._set("roughness_m", _in_range("roughness_m", self.roughness_m, 0.0, MAX_ROUGHNESS_M, "m"))
        self._set("cell_m", _in_range("cell_m", self.cell_m, *CELL_RANGE_M, "m"))
        self._set(
            "step_height_m",
            _in_range("step_height_m", self.step_height_m, -MAX_STEP_HEIGHT_M, MAX_STEP_HEIGHT_M, "m"),
        )
        self._set("step_length_m", _in_range("step_length_m", self.step_length_m, *STEP_LENGTH_RANGE_M, "m"))
        if self.kind == "steps" and self.step_length_m < 2.0 * self.cell_m:
            raise ValueError(
                f"terrain step_length_m={self.step_length_m!r} must span at least two cells of "
                f"cell_m={self.cell_m!r} m (>= {2.0 * self.cell_m:g} m): a heightfield's riser is one cell wide"
            )
        used = _USED_FIELDS[self.kind]
        defaults = TerrainSettings.__dataclass_fields__
        unused = [
            f"{f.name}={getattr(self, f.name)!r}"
            for f in fields(self)
            if f.name not in used and getattr(self, f.name) != defaults[f.name].default
        ]
        if unused:
            raise ValueError(
                f"terrain kind {self.kind!r} does not use {', '.join(unused)}; it uses {sorted(used - {'kind'})}"
                " (leave the others at their defaults, or pick the kind that uses them)"
            )

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)  # frozen: normalise a checked value in place

    @classmethod
    def from_value(cls, value: object, name: str = "terrain", cell_m: float | None = None) -> TerrainSettings:
        """``value`` as settings: a TerrainSettings, or a mapping of its fields (``cell_m``, when
        left out, is ``cell_m`` if given: the env's grid); anything else is a ValueError."""
        if isinstance(value, Mapping) and cell_m is not None:
            value = {"cell_m": cell_m} | dict(value)
        return dataclass_from(name, value, cls, example="{'kind': 'slope', 'slope_deg': 5}")


_USED_FIELDS: dict[str, frozenset[str]] = {
    "flat": frozenset({"kind", "cell_m"}),
    "slope": frozenset({"kind", "cell_m", "slope_deg"}),
    "rough": frozenset({"kind", "cell_m", "roughness_m"}),
    "steps": frozenset({"kind", "cell_m", "step_height_m", "step_length_m"}),
}


def _in_range(name: str, value: object, low: float, high: float, unit: str) -> float:
    number = real_number(f"terrain {name}", value, f"a finite number in [{low:g}, {high:g}] {unit}")
    if not (math.isfinite(number) and low <= number <= high):
        raise ValueError(f"terrain {name} must lie in [{low:g}, {high:g}] {unit}, got {value!r}")
    return number


def build_terrain_model(xml_file: str | Path, cell_m: float) -> mujoco.MjModel:
    """The MJCF (found by :func:`resolve_xml`) with a heightfield geom :data:`TERRAIN_GEOM` of
    ``cell_m`` cells over :data:`FIELD_X_M` x +-:data:`FIELD_HALF_WIDTH_M` beside its floor plane,
    a copy of the plane's contact and look; :class:`Terrain` makes one of the two the ground."""
    spec = mujoco.MjSpec.from_file(str(resolve_xml(xml_file)))
    floor = spec.geom(FLOOR_GEOM)
    if floor is None:
        raise ValueError(f"the MJCF {xml_file!s} has no geom named {FLOOR_GEOM!r} to lay the terrain by")
    ncol = math.ceil((FIELD_X_M[1] - FIELD_X_M[0]) / cell_m - 1e-9) + 1
    nrow = 2 * math.ceil(FIELD_HALF_WIDTH_M / cell_m - 1e-9) + 1
    half_x, half_y = (ncol - 1) * cell_m / 2.0, (nrow - 1) * cell_m / 2.0
    # the surface is pos_z + data * elevation with data in [0, 1]: data 0.5 is z = 0
    spec.add_hfield(
        name=TERRAIN_GEOM,
        nrow=nrow,
        ncol=ncol,
        size=[half_x, half_y, 2.0 * FIELD_HALF_RANGE_M, FIELD_BASE_M],
        userdata=[0.5] * (nrow * ncol),
    )
    spec.worldbody.add_geom(
        name=TERRAIN_GEOM,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=TERRAIN_GEOM,
        pos=[FIELD_X_M[0] + half_x, 0.0, -FIELD_HALF_RANGE_M],
        material=floor.material,
        contype=floor.contype,
        conaffinity=floor.conaffinity,
        friction=floor.friction,
        solref=floor.solref,
        solimp=floor.solimp,
        condim=floor.condim,
    )
    return spec.compile()


class Terrain:
    """The terrain model's two grounds, the floor plane (flat or tilted) and the heightfield (rough
    or stepped), and the episode's on one of them: its heights or tilt, the ground height under a
    point, where the robot stands at reset, and what ``info`` reports.

    Why two: a heightfield's contacts come from its cells' prisms, and a foot near a cell's edge
    gets the edge's normal (on a flat field tilted by 7 degrees, some contacts' normals were
    degrees off its surface's), so a slope is the plane itself, tilted, with exact normals; rough ground and steps, which have
    edges anyway, are the heightfield. The one not in use neither collides nor is drawn.
    """

    def __init__(self, model: mujoco.MjModel, settings: TerrainSettings) -> None:
        self.model, self.settings = model, settings
        self.floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
        """The floor plane's geom id."""
        self.geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TERRAIN_GEOM)
        """The heightfield's geom id."""
        self.hfield = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, TERRAIN_GEOM)
        """The heightfield's id (``mjr_uploadHField``'s)."""
        if self.floor < 0 or self.geom < 0 or model.geom_dataid[self.geom] != self.hfield:
            raise ValueError(
                f"the model needs a {FLOOR_GEOM!r} plane and a {TERRAIN_GEOM!r} heightfield geom "
                "(build_terrain_model makes them)"
            )
        level = np.array_equal(model.geom_quat[self.floor], [1.0, 0.0, 0.0, 0.0])
        if (
            model.geom_type[self.floor] != mujoco.mjtGeom.mjGEOM_PLANE
            or np.any(model.geom_pos[self.floor])
            or not level
        ):
            raise ValueError(
                f"the {FLOOR_GEOM!r} geom must be a level plane through the origin (a slope turns it "
                f"about the origin), got type {model.geom_type[self.floor]}, pos {model.geom_pos[self.floor]}, "
                f"quat {model.geom_quat[self.floor]}"
            )
        self.nrow, self.ncol = int(model.hfield_nrow[self.hfield]), int(model.hfield_ncol[self.hfield])
        half_x, half_y, self._elevation, _ = model.hfield_size[self.hfield].tolist()
        self.x0, self.y0 = float(model.geom_pos[self.geom][0]) - half_x, -half_y
        self.cell_m = 2.0 * half_x / (self.ncol - 1)
        self.xs = self.x0 + self.cell_m * np.arange(self.ncol)
        """x of each grid column, m."""
        self.ys = self.y0 + self.cell_m * np.arange(self.nrow)
        """y of each grid row, m."""
        self._data = model.hfield_data[
            model.hfield_adr[self.hfield] : model.hfield_adr[self.hfield] + self.nrow * self.ncol
        ].reshape(self.nrow, self.ncol)
        self.heights = np.zeros((self.nrow, self.ncol))
        """The episode's height at each grid vertex (rows along y, columns along x), m: the
        model's float32 data turned back into metres, as MuJoCo reads it."""
        self.episode, self.seed = settings, None
        self._tan_slope = 0.0
        self._collides = (int(model.geom_contype[self.floor]), int(model.geom_conaffinity[self.floor]))
        self._group = int(model.geom_group[self.floor])
        # the compiler marks a geom whose frame is its body's so that its pose is copied from the
        # body's, which would leave a tilt written into geom_quat unseen: the plane's is computed
        model.geom_sameframe[self.floor] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
        self._use(self.floor)

    @property
    def ground_geom(self) -> int:
        """The geom that is the ground this episode: the plane or the heightfield."""
        return self._ground

    def _use(self, ground: int) -> None:
        """Make ``ground`` the one that collides and is drawn; the other neither."""
        model = self.model
        for geom in (self.floor, self.geom):
            on = geom == ground
            model.geom_contype[geom], model.geom_conaffinity[geom] = self._collides if on else (0, 0)
            # renderers and viewers draw groups 0-2 by default
            model.geom_group[geom] = self._group if on else HIDDEN_GROUP
        self._ground = ground

    def check_episode(self, value: object) -> TerrainSettings:
        """An episode's terrain from ``reset``'s option (None: the env's), or a ValueError for one
        this model cannot give (another grid needs a new env)."""
        if value is None:
            return self.settings
        settings = TerrainSettings.from_value(value, "reset option 'terrain'", cell_m=self.settings.cell_m)
        if not math.isclose(settings.cell_m, self.settings.cell_m, rel_tol=1e-12):
            raise ValueError(
                f"reset option 'terrain': cell_m={settings.cell_m!r} is not this env's heightfield grid "
                f"(cell_m={self.settings.cell_m!r} m, compiled into its model); make a new env with "
                f"terrain={{'cell_m': {settings.cell_m!r}, ...}} for that grid"
            )
        return settings

    def begin_episode(self, settings: TerrainSettings, seed: int) -> None:
        """Write the episode's ground into the model (the renderer needs new heights uploaded:
        :meth:`OffscreenFrames.upload_heightfield`; a tilt is a geom pose and needs none)."""
        self.episode, self.seed = settings, seed
        heights = generate_heights(settings, self.xs, self.ys, np.random.default_rng(seed))
        self._data[...] = (heights + FIELD_HALF_RANGE_M) / self._elevation
        self.heights = self._data.astype(np.float64) * self._elevation - FIELD_HALF_RANGE_M
        self._use(self.geom if settings.kind in HEIGHTFIELD_KINDS else self.floor)
        angle = math.radians(settings.slope_deg) if settings.kind == "slope" else 0.0
        self._tan_slope = math.tan(angle)
        # uphill along +x is a rotation about y by -angle (+angle would take +x down); the plane
        # sits at the origin, so it turns about it
        self.model.geom_quat[self.floor] = [math.cos(-angle / 2.0), 0.0, math.sin(-angle / 2.0), 0.0]

    def ground_height(self, x: float, y: float) -> float:
        """World z of the ground straight below (x, y): on the plane x tan(slope), on the
        heightfield its surface as MuJoCo triangulates it (each cell split from its (r, c) corner
        to its (r + 1, c + 1) one); past the field's edge, its edge's height.

        On Python floats: the env asks once a step, and numpy's per-call overhead on one point
        was ten times the arithmetic (:meth:`ground_heights` maps it over arrays)."""
        if self._ground == self.floor:
            return x * self._tan_slope
        u = min(max((x - self.x0) / self.cell_m, 0.0), self.ncol - 1.0)
        v = min(max((y - self.y0) / self.cell_m, 0.0), self.nrow - 1.0)
        c, r = min(int(u), self.ncol - 2), min(int(v), self.nrow - 2)
        du, dv = u - c, v - r
        h = self.heights.item
        h00, h01, h10, h11 = h(r, c), h(r, c + 1), h(r + 1, c), h(r + 1, c + 1)
        if du >= dv:  # the triangle (r, c), (r, c + 1), (r + 1, c + 1)
            return h00 + du * (h01 - h00) + dv * (h11 - h01)
        return h00 + dv * (h10 - h00) + du * (h11 - h10)  # (r, c), (r + 1, c), (r + 1, c + 1)

    def ground_heights(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """:meth:`ground_height` at each of the points (x, y), broadcast."""
        return np.vectorize(self.ground_height, otypes=[float])(x, y)

    def place_robot(self, data: mujoco.MjData, root_qpos: int, foot_positions: np.ndarray) -> None:
        """Stand the robot, posed at the stand keyframe on z = 0, on this episode's ground: on a
        slope the whole pose is rotated with the floor about the origin, so the feet stay on it;
        elsewhere it is raised until its highest-standing foot just clears the ground."""
        root = slice(root_qpos, root_qpos + 7)
        pos, quat = data.qpos[root][:3].copy(), data.qpos[root][3:].copy()
        if self._ground == self.floor:
            tilt = self.model.geom_quat[self.floor]
            mujoco.mju_rotVecQuat(pos, pos.copy(), tilt)
            mujoco.mju_mulQuat(quat, tilt, quat.copy())
            data.qpos[root] = np.concatenate([pos, quat])
            return
        data.qpos[root_qpos + 2] += self._spawn_lift(foot_positions)
        # the lift is sampled across each foot; MuJoCo's own collision has the last word, so any
        # contact it still finds (a peak between the samples) lifts the robot out of it
        for _ in range(_SPAWN_TRIES):
            mujoco.mj_forward(self.model, data)
            depth = max((-float(data.contact.dist[i]) for i in range(data.ncon)), default=0.0)
            if depth <= 0.0:
                return
            data.qpos[root_qpos + 2] += depth + SPAWN_CLEARANCE_M
        raise RuntimeError(f"the robot could not be stood clear of the ground in {_SPAWN_TRIES} lifts")

    def _spawn_lift(self, foot_positions: np.ndarray) -> float:
        """How far to raise feet that rest on z = 0 so that none touches the ground: the largest
        ground-plus-sphere height over points across each foot's disc."""
        r = FOOT_RADIUS_M
        offsets = np.linspace(-r, r, _FOOTPRINT_STEPS)
        dx, dy = (a.ravel() for a in np.meshgrid(offsets, offsets))
        inside = dx**2 + dy**2 <= r**2
        dx, dy = dx[inside], dy[inside]
        cap = np.sqrt(r**2 - dx**2 - dy**2)  # the sphere's bottom over each point, from its centre
        x = foot_positions[:, :1] + dx
        y = foot_positions[:, 1:2] + dy
        # the foot centres sit at z = r: a point touches when the ground reaches r - cap
        needed = self.ground_heights(x, y) + cap - r
        return max(float(needed.max()), 0.0) + SPAWN_CLEARANCE_M

    def info(self) -> dict[str, Any]:
        """What ``info`` reports of the episode's ground."""
        settings = self.episode
        return {
            "terrain": settings.kind,
            "terrain_slope_deg": settings.slope_deg if settings.kind == "slope" else 0.0,
            "terrain_roughness_m": settings.roughness_m if settings.kind == "rough" else 0.0,
            "terrain_step_height_m": settings.step_height_m if settings.kind == "steps" else 0.0,
            "terrain_seed": self.seed,
        }


def generate_heights(
    settings: TerrainSettings, xs: np.ndarray, ys: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """The ground's height at each vertex of the grid ``ys`` x ``xs`` (rows along y), m, before
    any tilt; ``rng`` is drawn from only for rough ground."""
    shape = (len(ys), len(xs))
    if settings.kind == "rough":
        return rng.uniform(-settings.roughness_m, settings.roughness_m, shape)
    if settings.kind == "steps":
        treads = np.maximum(np.ceil((xs - STEPS_START_M) / settings.step_length_m), 0.0)
        staircase = np.clip(treads * settings.step_height_m, -FIELD_HALF_RANGE_M, FIELD_HALF_RANGE_M)
        return np.broadcast_to(staircase, shape).copy()
    return np.zeros(shape)


def floor_mesh(
    model: mujoco.MjModel, data: mujoco.MjData, x_range: tuple[float, float], y_range: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray] | None:
    """The ground's surface over the heightfield's grid points within ``x_range`` x ``y_range``, in
    world coordinates: vertices (n, 3) and triangles (m, 3, counter-clockwise from above), each
    cell split as MuJoCo splits it. The ground is the heightfield, or the floor plane (perhaps
    tilted) when that collides instead; None for a model without terrain (the MJCF's own plane)."""
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TERRAIN_GEOM)
    if geom < 0 or model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_HFIELD:
        return None
    field = int(model.geom_dataid[geom])
    nrow, ncol = int(model.hfield_nrow[field]), int(model.hfield_ncol[field])
    half_x, half_y, elevation, _ = model.hfield_size[field].tolist()
    xs = np.linspace(-half_x, half_x, ncol) + float(model.geom_pos[geom][0])
    ys = np.linspace(-half_y, half_y, nrow) + float(model.geom_pos[geom][1])
    cols = np.flatnonzero((xs >= x_range[0]) & (xs <= x_range[1]))
    rows = np.flatnonzero((ys >= y_range[0]) & (ys <= y_range[1]))
    if len(cols) < 2 or len(rows) < 2:
        return None
    gx, gy = np.meshgrid(xs[cols], ys[rows])
    if model.geom_contype[geom] or model.geom_conaffinity[geom]:
        adr = int(model.hfield_adr[field])
        data_grid = model.hfield_data[adr : adr + nrow * ncol].reshape(nrow, ncol)
        z = data_grid[np.ix_(rows, cols)].astype(np.float64) * elevation + float(data.geom_xpos[geom][2])
        vertices = np.stack([gx, gy, z], axis=-1).reshape(-1, 3)
    else:  # the plane: the grid's points on it, turned with it
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
        rotation, origin = data.geom_xmat[floor].reshape(3, 3), data.geom_xpos[floor]
        local = np.stack([gx, gy, np.zeros_like(gx)], axis=-1).reshape(-1, 3)
        vertices = local @ rotation.T + origin
    n = len(cols)
    corner = (np.arange(len(rows) - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    first = np.stack([corner, corner + 1, corner + n + 1], axis=1)
    second = np.stack([corner, corner + n + 1, corner + n], axis=1)
    return vertices, np.concatenate([first, second]).astype(np.uint32)


__all__ = [
    "CELL_RANGE_M",
    "FIELD_HALF_RANGE_M",
    "FIELD_HALF_WIDTH_M",
    "FIELD_X_M",
    "HEIGHTFIELD_KINDS",
    "MAX_ROUGHNESS_M",
    "MAX_SLOPE_DEG",
    "MAX_STEP_HEIGHT_M",
    "STEPS_START_M",
    "STEP_LENGTH_RANGE_M",
    "TERRAIN_GEOM",
    "TERRAIN_KINDS",
    "Ground",
    "Terrain",
    "TerrainSettings",
    "build_terrain_model",
    "floor_mesh",
    "generate_heights",
]


class Ground:
    """What the env stands on: the MJCF's own floor, untouched (``settings`` None: nothing drawn,
    nothing moved, heights are world z), or a :class:`Terrain` whose ground each episode lays."""

    def __init__(self, xml_file: str | Path, settings: TerrainSettings | None) -> None:
        self.terrain: Terrain | None = None
        """The heightfield floor and the episode's ground on it; None on the MJCF's own floor."""
        if settings is None:
            self.model = load_model(xml_file)
        else:
            self.model = build_terrain_model(xml_file, settings.cell_m)
            self.terrain = Terrain(self.model, settings)

    def begin_episode(self, option: object, np_random: np.random.Generator) -> bool:
        """Lay the episode's ground (``reset``'s ``terrain`` option, None: the env's), its seed drawn
        from ``np_random``; whether there is terrain (whose heights a renderer must be sent)."""
        if self.terrain is None:
            if option is not None:
                raise ValueError(
                    f"reset option 'terrain'={option!r} needs an env made with terrain (this one has "
                    "terrain=None: the MJCF's own flat floor); make it with terrain={'kind': 'flat'} "
                    "or any TerrainSettings, then set each episode's ground here"
                )
            return False
        settings = self.terrain.check_episode(option)
        self.terrain.begin_episode(settings, int(np_random.integers(2**63 - 1)))
        return True

    def show(self, frames: Any, viewer: Any) -> None:
        """Send the episode's heights to the renderer (``frames``) and the viewer (None: none) that
        draw them: their GL copies are made from the model once (a tilt is a geom pose: no upload)."""
        if self.terrain is not None:
            frames.upload_heightfield(self.terrain.hfield)
            if viewer is not None:
                viewer.update_hfield(self.terrain.hfield)

    def place_robot(self, data: mujoco.MjData, root_qpos: int, foot_positions: np.ndarray) -> None:
        """Stand the robot on the episode's ground (:meth:`Terrain.place_robot`); on the MJCF's
        floor the stand pose already does."""
        if self.terrain is not None:
            self.terrain.place_robot(data, root_qpos, foot_positions)

    def height_above(self, x: float, y: float, z: float) -> float:
        """The torso's height above the ground under it, not world z: on a 10 degree slope the
        ground is 0.18 m higher a metre uphill, so a world-z height would call a robot that walks
        downhill fallen and one lying on its belly uphill standing. The vertical distance (what a
        range sensor looking down reads); on the MJCF's floor (z = 0 everywhere) z itself, so its
        numbers stay bit for bit."""
        return z if self.terrain is None else z - self.terrain.ground_height(x, y)

    def info(self) -> dict[str, Any]:
        """What ``info`` reports of the episode's ground (nothing on the MJCF's floor)."""
        return {} if self.terrain is None else self.terrain.info()
