"""Rhythm generators that drive the hips: the seed's CPG and the procedural sine baseline.

Both produce the same thing, each leg's unscaled output y_i (amplitude r0) at every physics
substep of a control step, so the env composes either one with the same hip mapping. Started
settled, the CPG's LF output is r0 sin(2 pi f t), exactly the sine generator's, so in steady
state the two give the same hip targets and any difference comes from start-up and switches.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from cpg_env.core.cpg import CPG, SINE_ALIGNED_PHASE_RAD, ZeroLagMode
from cpg_env.core.feedback import (
    LegFeedbackSettings,
    LegPhaseFeedback,
    TouchdownFeedbackSettings,
    TouchdownPhaseFeedback,
)
from cpg_env.core.gaits import Gait, GaitSpec, resolve_gait
from cpg_env.core.lag_ramp import LagRamp

GENERATORS: tuple[str, ...] = ("cpg", "sine", "cpg_reset", "cpg_feedback", "cpg_leg_feedback")


class RhythmGenerator(Protocol):
    """What the env needs from a rhythm generator."""

    gait: Gait
    frequency_hz: float
    r0: float
    takes_feedback: bool
    """Whether :meth:`sense` does anything (the env skips the call on its hot path otherwise)."""

    def reset(self, gait: GaitSpec | Gait, frequency_hz: float) -> None:
        """Start a new episode at t = 0 with this gait and frequency."""

    def advance(self, duration_s: float, n_substeps: int) -> np.ndarray:
        """Leg outputs (n_substeps, 4), LF LH RH RF, at the end of each substep."""

    def switch(self, gait: GaitSpec | Gait | None = None, frequency_hz: float | None = None) -> None:
        """Change gait and/or frequency mid-episode."""

    def sense(self, foot_contacts: np.ndarray) -> None:
        """The feet's contacts (LF, LH, RH, RF) after each control step; open-loop generators
        ignore them."""

    @property
    def switch_progress(self) -> float:
        """How far the last gait switch has got, in [0, 1] (1: the new gait runs whole); the env
        moves the hip mapping to the new gait's by the same fraction."""

    @property
    def oscillator_phase(self) -> float:
        """The LF rhythm's phase, radians, in the CPG's convention (angle of (y0, y1))."""

    @property
    def neurons(self) -> np.ndarray:
        """The generator's internal state, for logging."""

    @property
    def leg_outputs(self) -> np.ndarray:
        """The four leg outputs now (LF, LH, RH, RF)."""


CPG_STARTS: tuple[str, ...] = ("settled", "cold")
"""How :class:`CPGGenerator` starts each episode (see :func:`cpg_env.core.cpg.start_state`)."""


class CPGGenerator:
    """The seed's CPG network (:class:`cpg_env.core.cpg.CPG`), started settled (default) or cold.

    ``start="cold"`` is the seed's start (y0 = 0.1, every other neuron 0): the legs grow to full
    amplitude at the oscillator's rate g, which is the only way g shows in an open-loop episode.

    ``switch_ramp_cycles`` > 0 moves the chain lags to a new gait's linearly over that many cycles
    (updated once per control step) instead of at once, and the frequency with them when the
    switch brings one (a new gait's tuned frequency). The seed's network switches at once and its
    chains then overshoot while they settle; the ramp carries the network across the limit cycles
    of the lags it passes (:meth:`CPG.carry_to_gait`), so every leg stays on its cycle. Left to
    settle on their own, chains near a full-cycle lag did not within a gait's 7 s: after trot ->
    pace, whose tuned RF chain lag is 0.94 cycle, RF still swung at 45 r0 in the last 2 s of the 7
    with the lags ramped over 3 cycles. It is not in the seed, so the default is 0. A switch of frequency alone is taken at
    once: the phase runs on continuously, and a chain's gain does not depend on the frequency.
    """

    name = "cpg"
    takes_feedback = False

    def __init__(
        self,
        gait: GaitSpec | Gait,
        frequency_hz: float,
        g: float,
        r0: float,
        zero_lag: ZeroLagMode = "exact",
        start: str = "settled",
        switch_ramp_cycles: float = 0.0,
    ) -> None:
        if start not in CPG_STARTS:
            raise ValueError(f"cpg start must be one of {CPG_STARTS}, got {start!r}")
        ramp = float(switch_ramp_cycles)
        if not (math.isfinite(ramp) and ramp >= 0.0):
            raise ValueError(f"switch_ramp_cycles must be a finite number >= 0, got {switch_ramp_cycles!r}")
        self.start = start
        self.switch_ramp_cycles = ramp
        self._ramp: LagRamp | None = None
        self.network = CPG(gait, frequency_hz=frequency_hz, g=g, r0=r0, zero_lag=zero_lag)

    gait = property(lambda self: self.network.gait)
    frequency_hz = property(lambda self: self.network.params.frequency_hz)
    r0 = property(lambda self: self.network.params.r0)

    def reset(self, gait: GaitSpec | Gait, frequency_hz: float) -> None:
        """Settle every neuron on the new gait's limit cycle, LF = r0 sin(2 pi f t) (or start cold)."""
        self._ramp = None
        self.network.set_gait(gait)
        self.network.set_params(frequency_hz=frequency_hz)
        self.network.reset(self.start, phase_rad=SINE_ALIGNED_PHASE_RAD)

    def advance(self, duration_s: float, n_substeps: int) -> np.ndarray:
        """Leg outputs at each substep (the CPG's exact discretisation)."""
        if self._ramp is not None:
            gait, frequency_hz = self._ramp.advance(duration_s)
            self.network.carry_to_gait(gait)
            if frequency_hz != self.frequency_hz:  # set_params re-splits the state: only when it moves
                self.network.set_params(frequency_hz=frequency_hz)
            if self._ramp.done:
                self._ramp = None
        return self.network.advance(duration_s, n_substeps)

    def switch(self, gait: GaitSpec | Gait | None = None, frequency_hz: float | None = None) -> None:
        """New lags or frequency. At once, the seed's switch: the neurons carry on and move there on
        their own dynamics; with ``switch_ramp_cycles`` > 0 a new gait's lags and frequency come
        through a ramp that carries the network across its limit cycles."""
        if gait is None or self.switch_ramp_cycles == 0.0:
            if frequency_hz is not None:
                self.network.set_params(frequency_hz=frequency_hz)
                if self._ramp is not None:  # a ramp under way runs on at the frequency asked for
                    self._ramp.start_hz = self._ramp.target_hz = self.frequency_hz
            if gait is not None:
                self.network.set_gait(resolve_gait(gait))
            return
        target = resolve_gait(gait)
        # from where the lags and frequency are now, part-way along a ramp if one is running
        start_hz = self.frequency_hz
        target_hz = start_hz if frequency_hz is None else float(frequency_hz)
        self._ramp = LagRamp(
            self.network.gait.chain_lags, target, self.switch_ramp_cycles, start_hz, target_hz
        )

    @property
    def switch_progress(self) -> float:
        """How far the last gait switch has got, in [0, 1]: 1 once the lags are the new gait's."""
        return 1.0 if self._ramp is None else self._ramp.progress

    def sense(self, foot_contacts: np.ndarray) -> None:
        """Open loop: the seed's network takes no sensory input."""

    @property
    def oscillator_phase(self) -> float:
        """Angle of (y0, y1)."""
        return self.network.oscillator_phase

    @property
    def neurons(self) -> np.ndarray:
        """y0..y13."""
        return self.network.state

    @property
    def leg_outputs(self) -> np.ndarray:
        """y0, y5, y9, y13."""
        return self.network.leg_outputs


class SineGenerator:
    """The procedural gait: y_i = r0 sin(psi(t) - 2 pi phase_i), psi' = 2 pi f.

    The clock psi accumulates, so a frequency change is continuous; a gait change jumps to the
    new table at once, as a sine table does.
    """

    name = "sine"
    takes_feedback = False

    def __init__(self, gait: GaitSpec | Gait, frequency_hz: float, r0: float) -> None:
        self.gait = resolve_gait(gait)
        self.frequency_hz = frequency_hz
        self.r0 = r0
        self._psi = 0.0

    def reset(self, gait: GaitSpec | Gait, frequency_hz: float) -> None:
        """Restart the clock at psi = 0."""
        self.gait = resolve_gait(gait)
        self.frequency_hz = frequency_hz
        self._psi = 0.0

    def advance(self, duration_s: float, n_substeps: int) -> np.ndarray:
        """Leg outputs at each substep, straight from the formula."""
        step = 2.0 * math.pi * self.frequency_hz * duration_s / n_substeps
        psi = self._psi + step * np.arange(1, n_substeps + 1)
        self._psi = float(psi[-1]) % (2.0 * math.pi)
        lags = 2.0 * math.pi * np.asarray(self.gait.phases)
        return self.r0 * np.sin(psi[:, None] - lags[None, :])

    def switch(self, gait: GaitSpec | Gait | None = None, frequency_hz: float | None = None) -> None:
        """New table or frequency, from the next substep on."""
        if gait is not None:
            self.gait = resolve_gait(gait)
        if frequency_hz is not None:
            self.frequency_hz = frequency_hz

    def sense(self, foot_contacts: np.ndarray) -> None:
        """Open loop: a sine table takes no sensory input."""

    switch_progress = 1.0
    """A sine table takes a switch whole, at once."""

    @property
    def oscillator_phase(self) -> float:
        """psi - pi/2 wrapped to (-pi, pi], the angle the settled CPG's (y0, y1) would have."""
        return math.remainder(self._psi + SINE_ALIGNED_PHASE_RAD, 2.0 * math.pi)

    @property
    def leg_outputs(self) -> np.ndarray:
        """The four leg outputs now."""
        lags = 2.0 * math.pi * np.asarray(self.gait.phases)
        return self.r0 * np.sin(self._psi - lags)

    @property
    def neurons(self) -> np.ndarray:
        """The four leg outputs (a sine table has no other state)."""
        return self.leg_outputs


PHASE_RESET_GAIN = 0.5
"""How far each LF touchdown pulls the CPG's phase to its reset phase (1 would jump all the way)."""
PHASE_RESET_REFRACTORY_CYCLES = 0.5
"""A touchdown this soon after the last one is a bounce, not a footfall: it resets nothing."""


class PhaseResetCPGGenerator(CPGGenerator):
    """The seed's CPG with sensory feedback: phase resetting at LF touchdown (opt-in).

    When the LF foot lands, the whole network is moved along its limit cycle
    (:meth:`cpg_env.core.cpg.CPG.shift_phase`) by ``PHASE_RESET_GAIN`` of the way from its phase then to
    the reset phase: the oscillator phase at LF's first touchdown of the episode. The CPG's cycle
    then follows LF's footfalls instead of running on regardless, as in phase-resetting CPG
    controllers (Aoi and Tsuchiya 2005; Righetti and Ijspeert 2008); the chains keep every other
    leg's lag behind LF. Between touchdowns it is the seed's open-loop network.
    """

    name = "cpg_reset"
    takes_feedback = True

    def reset(self, gait: GaitSpec | Gait, frequency_hz: float) -> None:
        """Settle the network; forget the reset phase (the episode's first touchdown sets it)."""
        super().reset(gait, frequency_hz)
        self._lf_down = True  # a touchdown needs a lift-off first: the robot starts standing
        self._reset_phase: float | None = None
        self._cycles_since_touchdown = math.inf

    def advance(self, duration_s: float, n_substeps: int) -> np.ndarray:
        """The open-loop network's outputs; counts the time since LF's last touchdown."""
        self._cycles_since_touchdown += duration_s * self.frequency_hz
        return super().advance(duration_s, n_substeps)

    def sense(self, foot_contacts: np.ndarray) -> None:
        """Reset the phase if LF has just landed."""
        down = bool(foot_contacts[0])
        landed = down and not self._lf_down
        self._lf_down = down
        if not landed or self._cycles_since_touchdown < PHASE_RESET_REFRACTORY_CYCLES:
            return
        self._cycles_since_touchdown = 0.0
        phase = self.oscillator_phase
        if self._reset_phase is None:
            self._reset_phase = phase
            return
        self.network.shift_phase(PHASE_RESET_GAIN * math.remainder(self._reset_phase - phase, 2.0 * math.pi))


class _TouchdownFeedbackCPG(CPGGenerator):
    """What the two touchdown-feedback CPGs share: their law (``law_type``, configured by a
    ``settings_type``), started afresh at every reset and at a switch to another gait (whose feet
    land elsewhere), and the cycles counted since, over which the law learns where each foot lands."""

    takes_feedback = True
    settings_type: type
    law_type: type

    def __init__(
        self,
        gait: GaitSpec | Gait,
        frequency_hz: float,
        g: float,
        r0: float,
        zero_lag: ZeroLagMode = "exact",
        start: str = "settled",
        switch_ramp_cycles: float = 0.0,
        feedback: object | None = None,
    ) -> None:
        super().__init__(gait, frequency_hz, g, r0, zero_lag, start, switch_ramp_cycles)
        self.feedback = self.law_type()
        self.set_feedback(feedback)
        self._cycles = 0.0

    def set_feedback(self, settings: object | None) -> None:
        """Use these gains (None: the defaults) from the next reset on."""
        kind = self.settings_type
        if settings is not None and not isinstance(settings, kind):
            raise ValueError(f"feedback must be a {kind.__name__} or None, got {settings!r}")
        self.feedback.settings = settings if settings is not None else kind()

    def reset(self, gait: GaitSpec | Gait, frequency_hz: float) -> None:
        """Settle the network; the law forgets what it learnt."""
        super().reset(gait, frequency_hz)
        self.feedback.reset()
        self._cycles = 0.0

    def advance(self, duration_s: float, n_substeps: int) -> np.ndarray:
        """The open-loop network's outputs; counts the cycles since the law started."""
        self._cycles += duration_s * self.frequency_hz
        return super().advance(duration_s, n_substeps)

    def switch(self, gait: GaitSpec | Gait | None = None, frequency_hz: float | None = None) -> None:
        """As the open loop; a new gait puts its feet elsewhere, so the law learns again from the
        cycles after the switch."""
        super().switch(gait, frequency_hz)
        if gait is not None:
            self.feedback.reset()
            self._cycles = 0.0


class FeedbackCPGGenerator(_TouchdownFeedbackCPG):
    """The seed's CPG with touchdown phase feedback on every foot (:mod:`cpg_env.core.feedback`).

    Between touchdowns, and at every touchdown within the dead band of where the undisturbed gait
    put that foot, it is the seed's open-loop network: no state is touched, so an undisturbed
    episode gives the open loop's hip targets bit for bit. A touchdown off its phase (after a
    kick) moves the whole network along its limit cycle (:meth:`cpg_env.core.cpg.CPG.shift_phase`)
    towards where the body is, so the rhythm waits for the body instead of driving it on; the
    chains keep every leg's lag behind LF. Unlike ``cpg_reset`` it learns where each foot lands
    from the settled cycles, not from the first touchdown out of standing, and listens to every
    foot that landed steadily then: it keeps all nine gaits on flat ground, where ``cpg_reset``
    loses walk_diagonal, pace and pronk. It does not recover from kicks faster than the open loop
    (the measurements, and why, are in :mod:`cpg_env.core.feedback`).
    """

    name = "cpg_feedback"
    settings_type = TouchdownFeedbackSettings
    law_type = TouchdownPhaseFeedback

    def sense(self, foot_contacts: np.ndarray) -> None:
        """Move the phase if a foot has just landed off its expected phase."""
        shift = self.feedback.update(foot_contacts, self.oscillator_phase, self._cycles)
        if shift != 0.0:
            self.network.shift_phase(shift)


class LegFeedbackCPGGenerator(_TouchdownFeedbackCPG):
    """The seed's CPG with per-leg touchdown feedback (:class:`cpg_env.core.feedback.LegPhaseFeedback`).

    The network runs as the seed has it; the feedback acts on each leg's output on its way to the
    hip mapping: leg i's output is moved along its own limit cycle by its offset delta_i,

        y_i' = y_i + r0 [cos(phi + 2 pi delta_i - L_i) - cos(phi - L_i)],

    phi the oscillator's phase and L_i the chains' accumulated lag to that leg (on the limit cycle
    y_i = r0 cos(phi - L_i), :func:`cpg_env.core.cpg.settled_state`; the deviation from it is kept,
    as :meth:`cpg_env.core.cpg.CPG.shift_phase` keeps it). So one leg's footfall can be moved
    without moving the rhythm or the other legs, which a shift of the one oscillator cannot do.
    While every offset is 0 (every listening foot lands within the dead band) the outputs are the
    open loop's, bit for bit. The oscillator's phase advances at omega exactly (its angular
    equation has no amplitude term), so phi at each substep is known from the step's start.
    """

    name = "cpg_leg_feedback"
    settings_type = LegFeedbackSettings
    law_type = LegPhaseFeedback
    _legs_now: np.ndarray | None = None
    """The four outputs with their offsets after the last advance; None while every offset is 0."""

    def reset(self, gait: GaitSpec | Gait, frequency_hz: float) -> None:
        """Settle the network; forget the expected touchdown phases and every leg's offset."""
        super().reset(gait, frequency_hz)
        self._legs_now = None

    def advance(self, duration_s: float, n_substeps: int) -> np.ndarray:
        """The open-loop network's outputs, each leg moved along its limit cycle by its offset."""
        phase_before = self.oscillator_phase
        cycles = duration_s * self.frequency_hz
        legs = super().advance(duration_s, n_substeps)  # (counts the cycles too)
        shifts = self.feedback.advance(cycles, n_substeps)
        if shifts is None:
            self._legs_now = None
            return legs
        chain = self.network.params.effective_lags()
        lags_rad = 2.0 * math.pi * np.cumsum([0.0, *chain])  # LF, LH, RH, RF down the chains
        substep = np.arange(1, n_substeps + 1)[:, None] / n_substeps
        phi = phase_before + 2.0 * math.pi * cycles * substep - lags_rad[None, :]
        legs = legs + self.r0 * (np.cos(phi + 2.0 * math.pi * shifts) - np.cos(phi))
        self._legs_now = legs[-1].copy()
        return legs

    def sense(self, foot_contacts: np.ndarray) -> None:
        """Correct the offset of each listening leg that has just landed off its expected phase."""
        self.feedback.update(foot_contacts, self.oscillator_phase, self._cycles)

    @property
    def leg_outputs(self) -> np.ndarray:
        """The four leg outputs now, each with its offset."""
        return self._legs_now.copy() if self._legs_now is not None else self.network.leg_outputs


def make_generator(
    kind: str,
    gait: GaitSpec | Gait,
    frequency_hz: float,
    g: float,
    r0: float,
    zero_lag: ZeroLagMode = "exact",
    cpg_start: str = "settled",
    switch_ramp_cycles: float = 0.0,
) -> CPGGenerator | SineGenerator:
    """Build the generator named ``kind`` (one of :data:`GENERATORS`); ``cpg_start`` and
    ``switch_ramp_cycles`` are the CPG's (see :class:`CPGGenerator`)."""
    if kind in ("cpg", "cpg_reset", "cpg_feedback", "cpg_leg_feedback"):
        cls = {
            "cpg": CPGGenerator,
            "cpg_reset": PhaseResetCPGGenerator,
            "cpg_feedback": FeedbackCPGGenerator,
            "cpg_leg_feedback": LegFeedbackCPGGenerator,
        }[kind]
        return cls(gait, frequency_hz, g, r0, zero_lag, cpg_start, switch_ramp_cycles)
    if cpg_start != "settled":
        raise ValueError(f"cpg_start={cpg_start!r} needs generator='cpg'; the sine gait has no transient")
    if switch_ramp_cycles != 0.0:
        raise ValueError(
            f"switch_ramp_cycles={switch_ramp_cycles!r} needs generator='cpg'; a sine table jumps by design"
        )
    if kind == "sine":
        return SineGenerator(gait, frequency_hz, r0)
    raise ValueError(f"generator must be one of {GENERATORS}, got {kind!r}")
