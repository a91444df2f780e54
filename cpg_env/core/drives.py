"""The env's hip drives: what an action means, and what runs the hips between actions.

:class:`ResidualDrive` (``action_mode="residual"``): the rhythm generator's leg outputs through the
gait's :class:`HipMapping`, the agent's 8-vector shifting the offsets and scaling the scales
(:meth:`HipMapping.with_residual`). :class:`DirectDrive` (``action_mode="direct"``): the action is
the four hip targets, and no generator runs. Each resets per episode, gives the hip targets of a
control step, and writes the observation rows it owns.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import numpy as np

from cpg_env.core.env_config import CPGQuadConfig
from cpg_env.core.gaits import Gait, resolve_gait
from cpg_env.core.generators import RhythmGenerator, make_generator
from cpg_env.core.mapping import HipMapping, TunedMappings, interpolate_mappings
from cpg_env.core.observation import (
    DIRECT_OBSERVATION_PARTS,
    OBSERVATION_PARTS,
    ObservationSources,
    gait_encoding,
)
from cpg_env.core.robot import HIP_RANGE_RAD
from cpg_env.core.schedule import ScheduleEntry, parse_schedule

_FLOAT64 = np.dtype(np.float64)


class ActionCheck:
    """An action as a fresh float64 array, clipped to [-1, 1], or a ValueError naming what is wrong.

    Called every step, so it is written for speed: an ndarray of float64 skips ``asarray``'s
    argument parsing, and the finiteness and range checks run on Python floats, which for a
    handful of numbers is cheaper than numpy's reductions.
    """

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = shape

    def __call__(self, action: Any) -> np.ndarray:
        """The checked action (a copy: it is kept as the previous action)."""
        if type(action) is np.ndarray and action.dtype is _FLOAT64:
            a = action
        else:
            try:
                a = action if type(action) is np.ndarray else np.asarray(action)
            except ValueError as error:  # a ragged nesting
                raise self._not_real_numbers(action, str(error)) from None
            # asarray to float64 would drop a complex action's imaginary part, read True as 1
            # and give a bare "could not convert" for strings
            if a.dtype.kind not in "fiu":
                raise self._not_real_numbers(action, f"dtype {a.dtype}")
            a = np.asarray(a, np.float64)
        if a.shape != self.shape:
            raise ValueError(f"action must have shape {self.shape}, got {np.shape(action)}")
        values = a.tolist()
        # a sum is non-finite if any term is (or if it overflows: then ask numpy)
        if not math.isfinite(sum(values)) and not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {values}")
        if min(values) < -1.0 or max(values) > 1.0:
            # the clip ufunc (the ndarray method), not np.minimum of np.maximum, which slow the
            # physics that follows (see robot._Substeps.run)
            return a.clip(-1.0, 1.0)
        return a.copy()

    def _not_real_numbers(self, action: object, what: str) -> ValueError:
        return ValueError(
            f"action must be real numbers (a float or int array of shape {self.shape}), got {what}: {action!r}"
        )


class FastResidual:
    """:meth:`HipMapping.with_residual` for one episode's mapping, as three in-place 8-vector
    operations, ``(a * gain + base) * factor``: the same IEEE operations (the factor 1.0 on the
    offsets is exact), bit-identical (tests/test_env.py checks it), into one (2, 4) buffer whose
    rows are the offsets and the scales (read them before the next call).

    Written for speed (the env calls it every step): the ``out`` arrays are passed by position,
    which numpy parses faster than the keyword, and :meth:`tiled` repeats the rows for a
    control step's substeps."""

    def __init__(self, mapping: HipMapping, max_offset_rad: float, max_scale_frac: float) -> None:
        self.gain = np.repeat([max_offset_rad, max_scale_frac], 4)
        self.base = np.concatenate([mapping.offsets(), np.ones(4)])
        self.factor = np.concatenate([np.ones(4), mapping.scales()])
        self._views()

    def _views(self) -> None:
        buffer = np.empty((2, 4))
        self._flat, self._rows, self._column = buffer.reshape(8), tuple(buffer), buffer[:, None, :]
        self._tiles: dict[int, np.ndarray] = {}

    def __call__(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The offsets and scales under ``action`` (views into the buffer)."""
        mapped = self._flat
        np.multiply(action, self.gain, mapped)
        np.add(mapped, self.base, mapped)
        np.multiply(mapped, self.factor, mapped)
        return self._rows

    def tiled(self, action: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The offsets and scales under ``action``, each repeated in n rows, (n, 4) (read them
        before the next call): a product with the (n, 4) leg outputs of the same shape runs
        numpy's plain loop, not its broadcasting, a third of the cost (measured: 0.5 against
        1.6 us for each of the two, the tiling 0.6)."""
        self(action)
        tiles = self._tiles.get(n)
        if tiles is None:
            tiles = self._tiles[n] = np.empty((2, n, 4))
        tiles[...] = self._column
        return tiles[0], tiles[1]

    def __getstate__(self) -> dict:
        return {"gain": self.gain, "base": self.base, "factor": self.factor}

    def __setstate__(self, state: dict) -> None:
        # pickling would turn the buffer's views into copies: rebuild them
        self.__dict__.update(state)
        self._views()


class ResidualDrive:
    """The rhythm generator drives the hips through the gait's mapping; the action is a residual."""

    n_actions = 8
    observation_parts = OBSERVATION_PARTS

    def __init__(self, config: CPGQuadConfig, tuned: TunedMappings) -> None:
        self.config = config
        self._tuned = tuned
        self.generator: RhythmGenerator | None = make_generator(
            config.generator,
            resolve_gait(config.gait),
            1.0,
            config.g,
            config.r0,
            config.zero_lag,
            config.cpg_start,
            config.switch_ramp_cycles,
        )
        self.generator_kind: str | None = config.generator
        self.mapping: HipMapping | None = None
        self.schedule: tuple[ScheduleEntry, ...] = ()
        self._encoded: Gait | None = None

    def reset(self, gait: Gait, options: Mapping[str, Any]) -> None:
        """Settle the generator on the episode's gait, frequency and mapping, and take its schedule."""
        schedule = options.get("schedule")
        self.schedule = () if schedule is None else parse_schedule(schedule)
        self._next_switch = 0
        frequency = options.get("frequency_hz")
        mapping, frequency = self._tuned.settings_for(
            gait, self.config.mapping, self.config.frequency_hz if frequency is None else frequency
        )
        # the feet should land on the table; the CPG runs it less the hind legs' measured delay
        self.generator.reset(mapping.commanded(gait), frequency)
        self._set_mapping(mapping)
        self._switch_from = self._switch_to = mapping
        self.legs_now = self.generator.leg_outputs
        self._encoded = None  # a new episode's observation: write the gait encoding afresh

    def _set_mapping(self, mapping: HipMapping) -> None:
        """Drive the hips through ``mapping`` from the next control step on."""
        self.mapping = mapping
        self._offsets, self._scales = mapping.offsets(), mapping.scales()
        self.residual = FastResidual(mapping, self.config.max_offset_rad, self.config.max_scale_frac)
        self._mapping_info = asdict(mapping)

    def switches(self, t: float) -> list[Gait]:
        """Apply the schedule's switches due at ``t``; the gaits switched to, in order.

        A gait switch brings the new gait's own mapping and frequency (the rule of
        :meth:`TunedMappings.settings_for`, as at reset: the entry's ``frequency_hz`` wins, then
        the env's ``frequency_hz`` and ``mapping`` settings, then the gait's tuned set), so a switch
        to trot walks as a trot episode does. The generator takes them over ``switch_ramp_cycles``
        (the sine table and an unramped CPG at once), and the mapping moves with it: at each control
        step it is :func:`interpolate_mappings` by the generator's ``switch_progress``.
        """
        gaits = []
        while self._next_switch < len(self.schedule) and t >= self.schedule[self._next_switch].time_s - 1e-9:
            entry = self.schedule[self._next_switch]
            self._next_switch += 1
            if entry.gait is None:
                self.generator.switch(None, entry.frequency_hz)
                continue
            gaits.append(entry.gait)
            mapping, frequency = self._tuned.settings_for(
                entry.gait,
                self.config.mapping,
                self.config.frequency_hz if entry.frequency_hz is None else entry.frequency_hz,
            )
            # from where the hips are now, part-way from an earlier switch's mapping if need be
            self._switch_from, self._switch_to = self.mapping, mapping
            self.generator.switch(mapping.commanded(entry.gait), frequency)
        return gaits

    def hip_targets(self, action: np.ndarray, dt: float, n_substeps: int) -> np.ndarray:
        """The hip targets at each of the control step's substeps, (n_substeps, 4)."""
        legs = self.generator.advance(dt, n_substeps)
        if self.mapping is not self._switch_to:  # a gait switch's mapping on its way in
            progress = self.generator.switch_progress
            self._set_mapping(interpolate_mappings(self._switch_from, self._switch_to, progress))
        offsets, scales = self.residual.tiled(action, n_substeps)
        # the legs at the step's end, for the observation (the generator's own leg_outputs to
        # rounding, without recomputing them)
        self.legs_now = legs[-1]
        targets = np.multiply(legs, scales)  # offsets + scales * legs, the second op in place
        np.add(targets, offsets, targets)
        return targets

    def hip_targets_now(self) -> np.ndarray:
        """The hip targets at the generator's present outputs and a zero residual."""
        return self._offsets + self._scales * self.generator.leg_outputs

    @property
    def phase(self) -> float:
        """The oscillator phase (rad)."""
        return self.generator.oscillator_phase

    @property
    def gait(self) -> Gait:
        """The gait the generator runs now (a schedule switches it)."""
        return self.generator.gait

    def observe(
        self, obs: np.ndarray, sources: ObservationSources, height, heading, contacts, phase, action
    ) -> None:
        """Write the observation into ``obs``: the body's rows, the rhythm's, the gait encoding and
        the previous ``action``."""
        gait = self.generator.gait
        if self._encoded is not gait:  # the encoding changes only at resets and gait switches
            sources.hold_encoding(gait_encoding(gait))
            self._encoded = gait
        sources.observe(obs, height, heading, contacts, phase, self.legs_now, self.config.r0, action)

    def info(self, phase: float) -> dict[str, Any]:
        """The rhythm's part of ``info``."""
        generator = self.generator
        return {
            "frequency_hz": generator.frequency_hz,
            "oscillator_phase": phase,
            "mapping": self._mapping_info.copy(),
        }

    def sense(self, contacts: np.ndarray) -> None:
        """Feed the step's foot contacts to a generator that takes them (phase resetting)."""
        if self.generator.takes_feedback:
            self.generator.sense(contacts)


class DirectDrive:
    """The action is the four hip targets, as a fraction of their range (a * pi/2); no generator."""

    n_actions = 4
    observation_parts = DIRECT_OBSERVATION_PARTS
    generator: RhythmGenerator | None = None
    generator_kind: str | None = None
    mapping: HipMapping | None = None
    schedule: tuple[ScheduleEntry, ...] = ()
    phase = math.nan

    def __init__(self, config: CPGQuadConfig, tuned: TunedMappings) -> None:
        self.config = config

    def reset(self, gait: Gait, options: Mapping[str, Any]) -> None:
        """Refuse the options that set a rhythm; the gait only labels the episode."""
        self.gait = gait
        rhythm = sorted(key for key in ("frequency_hz", "schedule") if options.get(key) is not None)
        if rhythm:
            raise ValueError(
                f"reset options {rhythm} set the rhythm generator, which action_mode='direct' does "
                "not run; use action_mode='residual', or only the gait option (a label here)"
            )

    def switches(self, t: float) -> list[Gait]:
        """No schedule: nothing switches."""
        return []

    def hip_targets(self, action: np.ndarray, dt: float, n_substeps: int) -> np.ndarray:
        """The action's hip targets, held over the substeps, (n_substeps, 4)."""
        return np.broadcast_to(action * HIP_RANGE_RAD[1], (n_substeps, 4))

    def hip_targets_now(self) -> np.ndarray:
        """Zero hip targets: the direct drive holds none before its first action."""
        return np.zeros(4)

    def observe(
        self, obs: np.ndarray, sources: ObservationSources, height, heading, contacts, phase, action
    ) -> None:
        """Write the observation into ``obs``: the body's rows and the previous ``action``."""
        sources.observe_body(obs, height, heading, contacts, action)

    def info(self, phase: float) -> dict[str, Any]:
        """No rhythm: nothing to add to ``info``."""
        return {}

    def sense(self, contacts: np.ndarray) -> None:
        """No generator to feed."""


def make_drive(config: CPGQuadConfig, tuned: TunedMappings) -> ResidualDrive | DirectDrive:
    """The drive ``config.action_mode`` names."""
    return (ResidualDrive if config.action_mode == "residual" else DirectDrive)(config, tuned)


__all__ = ["ActionCheck", "DirectDrive", "FastResidual", "ResidualDrive", "make_drive"]
