"""Touchdown phase feedback: how far a CPG's phase, or one leg's, should move when the feet land off their phase.

Plain arithmetic on the oscillator phase and four foot contacts (nothing here knows about MuJoCo),
so a recorded or synthetic contact trace drives it as the env does. Two laws: the whole-network
law (:class:`TouchdownPhaseFeedback`, ``generator="cpg_feedback"``) and the per-leg law
(:class:`LegPhaseFeedback`, ``generator="cpg_leg_feedback"``, below), which learns the touchdowns
the same way. The whole-network law, per control step:

* a *touchdown* of leg i is a contact after a sample without one, at least ``refractory_cycles``
  after that leg's previous touchdown (sooner is a bounce, not a footfall);
* the first touchdowns, from cycle ``calibration_start_cycles`` for ``calibration_cycles`` cycles,
  set each leg's *expected phase* e_i: the circular mean of the oscillator phase at its touchdowns
  (where the undisturbed body puts that foot down: the mapping's hind delay and the body's own
  dynamics are in it, so no table has to predict it). Only a leg whose touchdowns were locked
  then (phase locking R >= ``min_locking``) listens afterwards: on the tuned gaits the hind feet
  often land twice or drift by 0.2-0.5 cycle with no disturbance at all, and a phase pulled by
  them would be pulled by noise;
* after that, a touchdown at phase p has the error d_i = wrap(p - e_i) in [-1/2, 1/2) cycle; one
  beyond ``max_error_cycles`` is a stray step and is ignored, and of the others only the part
  outside the dead band, d_i - clip(d_i, -deadband, deadband), counts: the steady
  jitter of an undisturbed gait moves nothing, so there the CPG is the open loop, bit for bit;
* the phase moves by ``-gain / n * 2 pi * (that part)``, n the legs that listen: a foot that
  lands late (the body behind the oscillator) holds the oscillator back, one that lands early
  moves it on. Each touchdown corrects its share, so a cycle in which every listening foot is off
  by d corrects ``gain * d`` in all (a loop gain <= 1 per cycle cannot overshoot), and feet that
  disagree (a sideways kick rolls the body, so one side lands early and the other late) cancel.

It is phase resetting (Aoi and Tsuchiya 2005; Righetti and Ijspeert 2008) on every foot, with the
reset phase learnt from the body rather than set at the first touchdown, and a dead band so that
it is zero when every foot lands where it should, as Tegotae's feedback is (Owaki et al. 2013).

What the measurements chose (``python scripts/measure_recovery.py``: trot, pace, bound, pronk,
sideways kicks of 0.5 and 1.0 m/s every 3 s from t = 4 s; and ``--flat`` on all nine gaits):

* on flat ground the law keeps every gait as the open loop does (10 seeds), and leaves the hip
  targets bit-identical on trot, bound and walk_diagonal. A first version (expected phases from
  cycles 1-4, each touchdown corrected by 0.3 of its error, dead band 0.08, every leg listening)
  lost trot, canter and walk_lateral: in those cycles the bound's hind feet, and the canter's RF,
  still drift, and the hind feet of most gaits step twice now and then;
* after kicks no setting tried recovered in fewer cycles than the open loop on all four gaits:
  gains 0.25, 0.5 and 1.0, dead bands 0.05, 0.1 and 0.15 cycle, the opposite sign (the rhythm
  pushing the body back instead of following it: as often better as worse), and a variant (not
  kept) that shifted only the landing leg's chain instead of the whole network, which fell more. The
  smallest gain moved the flat-ground hip targets least and is the default;
* why: just after a 1.0 m/s kick the feet the law listens to still land within 0.01-0.04 cycle
  of their phase on the bound and the pace (the recovery table's ``touchdown error``), while the
  hind feet lose their one clean step a cycle (``hind off after`` 0.7-1.0). The rhythm and the
  body are not out of phase; the footfall pattern is broken, and a phase shift of the one
  oscillator the seed's network has cannot mend a pattern. On the trot the errors are larger
  (median 0.24 cycle with the open loop, 0.20 with the feedback) and the law corrects them, but
  the footfalls come back no sooner.

The per-leg law (:class:`LegPhaseFeedback`) aims at the pattern instead: it moves each hind leg's
hip rhythm on its own, by an offset delta_i that the leg's own touchdown errors (the same d_i,
same dead band and stray-step bound) build up and that decays back to 0; the generator shifts
that leg's output along its limit cycle by delta_i (:class:`cpg_env.core.generators.LegFeedbackCPGGenerator`),
so the oscillator, the chains and the other legs run as the seed has them. What the measurements
chose (sideways kicks as above, seeds 3000-3019 unless said; "recovered": entrained again within
2 cycles; sine table for reference):

* on flat ground it keeps all nine gaits as the open loop does (10 seeds each, the same episodes
  entrained), bit for bit on walk_diagonal, trot, bound and rotary_gallop;
* the hind legs only (``legs="hind"``), gain 0.5, decay 1 cycle: after 1.0 m/s kicks trot 61/100
  kicks recovered (sine 63), bound 79/100 (74), pace after 0.5 m/s 11/100 (5); the 0.5 m/s kicks
  on trot, bound and pronk are recovered from within 2 cycles by every generator (98-100/100);
  pace and pronk at 1.0 m/s fall (17-18/20 and 20/20 episodes) whatever drives them. Gaps of a
  few kicks are within what the start-up alone makes: the open-loop CPG, the sine table's twin
  once settled, recovers 77 of the bound's 100 kicks to the table's 74. Gains 0.25-1.0
  and decays of 1-2 cycles gave trot 50-66 and bound 74-79 of 100: no setting is clearly better
  than the sine table on the trot. On 20 fresh seeds (3020-3039), chosen after the settings were,
  it and the sine table are level: trot 66 and 65, bound 76 and 77 (sine falls once), pace 5 and
  5 of 100, and it recovers 93 of the pronk's 0.5 m/s kicks to the table's 96;
* all four legs instead: trot 46-50/100 (gains 0.25-0.5), and with gain 1.0 the trot falls on
  10-16 of 20 episodes; adding the whole-network law on top: trot 58, bound 71 of 100;
* not kept (seeds 3000-3004 or 3000-3009, 1.0 m/s; sine 16/25 and 35/50 on trot, 19/25 and
  37/50 on bound; every listening leg): holding a leg whose foot is late at its touchdown posture
  until it lands (up to 0.3 cycle), while it also held legs whose feet were down, let the pace
  survive 1.0 m/s kicks (2/5 falls against 5/5) but made the kicked trot fall (2-3/5) and the
  unkicked pronk (4/5); holding only feet in the air, the trot and the pace fell on 2/5 and 4/5;
  the opposite, running a late leg's rhythm ahead at 1.5-2x until it lands: trot 15/25 and 10/25;
  resetting a leg's rhythm to
  where its foot landed (the per-leg ``cpg_feedback``): trot 8/17 with 2 falls, 22/42 with 2
  falls when slewed over half a cycle; measuring the error on the leg's offset rhythm instead of
  the oscillator's cycle (all legs, gain 0.25): trot 28/50, bound 41/50; on top of the law, a
  reach reflex that moves the output of any foot still in the air 0.1 cycle after it was due by
  +-0.3 or +-1.0 r0 until it lands: trot 4/24 (8 falls in 10), 17/40 (3), 19/42 (2) and 30/50,
  bound 37-40/50;
* why it cannot do more: in the two 2-cycle windows after each 1.0 m/s kick (sine, seeds
  3000-3009, 80 windows per gait), the legs that fail their bounds mostly miss a step or step
  twice, or land off their cycle's clean window: on the trot 47 missed steps, 20 extra ones and
  48 unclean cycles against 18 lags off the table; on the bound 47 unlocked legs, 39 unclean, 25
  missed, 18 extra and 12 lags; on the pace after 0.5 m/s kicks 76 missed and 76 lags. A phase
  offset moves when a foot lands; it cannot make a foot that does not reach the ground land, or
  keep one that bounces down, which is most of what the kicks break.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cpg_env.core.checks import is_real_number

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class TouchdownFeedbackSettings:
    """The law's gains and windows (see the module docstring); every value is checked here."""

    gain: float = 0.25
    """Fraction of a touchdown's phase error (beyond the dead band) corrected at once, in (0, 1]."""
    deadband_cycles: float = 0.1
    """Touchdown phase errors up to this many cycles are the gait's own jitter, in [0, 0.5)."""
    calibration_start_cycles: float = 4.0
    """Cycles after reset before the expected phases are learnt, >= 0: out of standing, the hind
    feet of the tuned bound still drift 0.1-0.2 cycle over the first ones."""
    calibration_cycles: float = 3.0
    """Cycles over which the expected phases are learnt, > 0."""
    refractory_cycles: float = 0.5
    """A leg's touchdown this soon after its last one is a bounce, in [0, 1)."""
    min_locking: float = 0.95
    """Least phase locking R of a leg's calibration touchdowns for it to listen, in [0, 1]."""
    max_error_cycles: float = 0.3
    """A touchdown further than this from its expected phase is a stray step (a double step lands
    half a cycle off), not the rhythm off: it moves nothing. In (deadband_cycles, 0.5]."""

    def __post_init__(self) -> None:
        _check("gain", self.gain, 0.0, 1.0, low_open=True, meaning="a fraction of the error corrected")
        _check("deadband_cycles", self.deadband_cycles, 0.0, 0.5, high_open=True, meaning="a phase in cycles")
        _check("calibration_start_cycles", self.calibration_start_cycles, 0.0, math.inf, meaning="cycles")
        _check("calibration_cycles", self.calibration_cycles, 0.0, math.inf, low_open=True, meaning="cycles")
        _check("refractory_cycles", self.refractory_cycles, 0.0, 1.0, high_open=True, meaning="cycles")
        _check("min_locking", self.min_locking, 0.0, 1.0, meaning="a phase locking R")
        _check("max_error_cycles", self.max_error_cycles, self.deadband_cycles, 0.5, low_open=True,
               meaning="a phase in cycles, beyond deadband_cycles")  # fmt: skip


def _check(
    name: str,
    value: object,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = False,
    meaning: str,
) -> None:
    """Refuse a setting outside its range, naming it, the value and the range."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open or math.isinf(high) else ']'}"
    ok = is_real_number(value) and math.isfinite(float(value))  # type: ignore[arg-type]
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        raise ValueError(f"feedback {name} must be a finite number in {interval} ({meaning}), got {value!r}")


def wrap_cycles(phase: float) -> float:
    """A phase difference in cycles, wrapped to [-0.5, 0.5)."""
    return (phase + 0.5) % 1.0 - 0.5


class TouchdownPhaseFeedback:
    """The law's state through an episode: each leg's last contact, last touchdown and expected phase."""

    def __init__(self, settings: TouchdownFeedbackSettings | None = None) -> None:
        self.settings = settings if settings is not None else TouchdownFeedbackSettings()
        self.reset()

    def reset(self) -> None:
        """Forget the episode: the feet start down (a touchdown needs a lift-off first), nothing learnt."""
        self._down = [True] * 4
        self._learnt = False
        self._listening = 0
        self._last_touchdown = [-math.inf] * 4
        self._calibration: list[list[complex]] = [[], [], [], []]
        self.expected_phase: list[float | None] = [None] * 4
        """Each leg's expected touchdown phase in cycles, [0, 1); None until learnt, and for a leg
        that does not listen (it never landed while learning, or not at a steady phase)."""
        self.last_error_cycles: list[float] = [math.nan] * 4
        """Each leg's latest touchdown error after calibration (before the dead band), cycles."""

    @property
    def calibrated(self) -> bool:
        """Whether the expected phases are learnt."""
        return self._learnt

    def update(self, contacts: Sequence[bool], phase_rad: float, cycle: float) -> float:
        """Take a control step's contacts, the oscillator phase then and the cycles since reset;
        return the phase shift (rad) to apply to the network now (0.0 when nothing is off)."""
        s = self.settings
        shift_cycles = 0.0
        phase = (phase_rad / _TWO_PI) % 1.0
        calibration_end = s.calibration_start_cycles + s.calibration_cycles
        if not self._learnt and cycle >= calibration_end:
            self._finish_calibration()
        for leg in range(4):
            down = bool(contacts[leg])
            landed = down and not self._down[leg]
            self._down[leg] = down
            if not landed or cycle - self._last_touchdown[leg] < s.refractory_cycles:
                continue
            self._last_touchdown[leg] = cycle
            if not self._learnt:
                if cycle >= s.calibration_start_cycles:
                    self._calibration[leg].append(
                        complex(math.cos(_TWO_PI * phase), math.sin(_TWO_PI * phase))
                    )
                continue
            expected = self.expected_phase[leg]
            if expected is None:
                continue
            error = wrap_cycles(phase - expected)
            self.last_error_cycles[leg] = error
            if abs(error) > s.max_error_cycles:
                continue
            beyond = error - min(s.deadband_cycles, max(-s.deadband_cycles, error))
            shift_cycles -= s.gain * beyond / self._listening
        return _TWO_PI * shift_cycles

    def _finish_calibration(self) -> None:
        for leg, units in enumerate(self._calibration):
            # two touchdowns at least: a single one is locked by definition
            if len(units) >= 2:
                mean = sum(units) / len(units)
                if abs(mean) >= self.settings.min_locking:
                    self.expected_phase[leg] = (math.atan2(mean.imag, mean.real) / _TWO_PI) % 1.0
        self._listening = sum(e is not None for e in self.expected_phase)
        self._learnt = True


_NEGLIGIBLE_SHIFT_CYCLES = 1e-4
LEG_FEEDBACK_LEGS: dict[str, tuple[bool, bool, bool, bool]] = {
    "hind": (False, True, True, False),
    "all": (True, True, True, True),
    "front": (True, False, False, True),
}
"""Which legs :class:`LegPhaseFeedback` may move, as masks in LEGS order (LF, LH, RH, RF)."""


@dataclass(frozen=True)
class LegFeedbackSettings:
    """The per-leg law's gains (see :class:`LegPhaseFeedback`); every value is checked here."""

    gain: float = 0.5
    """Fraction of a touchdown's phase error beyond the dead band by which that leg's hip rhythm
    is moved, the other way (a late foot's rhythm is advanced), in (0, 1]."""
    deadband_cycles: float = 0.1
    """Touchdown phase errors up to this many cycles are the gait's own jitter, in [0, 0.5)."""
    decay_cycles: float = 1.0
    """Time constant, in cycles of the rhythm, with which each leg's offset returns to 0, > 0."""
    max_shift_cycles: float = 0.4
    """Largest offset of a leg's rhythm, cycles, in (0, 0.5]."""
    legs: str = "hind"
    """The legs the law moves: ``hind``, ``all`` or ``front`` (:data:`LEG_FEEDBACK_LEGS`)."""
    touchdowns: TouchdownFeedbackSettings = TouchdownFeedbackSettings()
    """How touchdowns are told from bounces and stray steps and the expected phases learnt (its
    ``calibration_*``, ``refractory_cycles``, ``min_locking`` and ``max_error_cycles``; its
    ``gain`` and ``deadband_cycles`` belong to the whole-network law and are not used here)."""

    def __post_init__(self) -> None:
        _check("gain", self.gain, 0.0, 1.0, low_open=True, meaning="a fraction of the error")
        _check("deadband_cycles", self.deadband_cycles, 0.0, 0.5, high_open=True, meaning="a phase in cycles")
        _check("decay_cycles", self.decay_cycles, 0.0, math.inf, low_open=True, meaning="cycles")
        _check(
            "max_shift_cycles", self.max_shift_cycles, 0.0, 0.5, low_open=True, meaning="a phase in cycles"
        )
        if self.legs not in LEG_FEEDBACK_LEGS:
            raise ValueError(f"feedback legs must be one of {tuple(LEG_FEEDBACK_LEGS)}, got {self.legs!r}")
        if not isinstance(self.touchdowns, TouchdownFeedbackSettings):
            raise ValueError(
                f"feedback touchdowns must be a TouchdownFeedbackSettings, got {self.touchdowns!r}"
            )


class LegPhaseFeedback:
    """Each leg's phase offset delta_i (cycles) through an episode, from that leg's own touchdowns.

    The touchdowns, the expected phases e_i and the legs that listen are those of a
    :class:`TouchdownPhaseFeedback` run alongside (its whole-network shift is not used). At a
    touchdown of a listening leg the law may move, at oscillator phase p, the footfall's error
    d_i = wrap(p - e_i) moves that leg's offset by ``gain`` times its part beyond the dead band:
    a foot that lands late gets its hip rhythm advanced, so that its next swing comes sooner and
    its next footfall closer to e_i; an early one is held back. Repeated at each touchdown, this
    integrates the footfall's error away. Between touchdowns the offset decays towards 0 with
    ``decay_cycles``, so that once the body is back the leg rejoins the open loop's pattern (and,
    once the offset is negligible, is the open loop bit for bit). An error beyond
    ``max_error_cycles`` is a stray step (a double step lands half a cycle off) and moves nothing.
    """

    def __init__(self, settings: LegFeedbackSettings | None = None) -> None:
        self.settings = settings if settings is not None else LegFeedbackSettings()
        self.reset()

    def reset(self) -> None:
        """Forget the episode: every offset 0, nothing learnt."""
        self.touchdowns = TouchdownPhaseFeedback(self.settings.touchdowns)
        self.shift_cycles = [0.0] * 4
        """Each leg's offset now, cycles (positive: that leg's rhythm runs ahead of the network's)."""
        self._correction = [0.0] * 4

    def advance(self, cycles: float, n_substeps: int) -> np.ndarray | None:
        """Move the offsets on by ``cycles`` of the rhythm; return them at each substep's end,
        (n_substeps, 4) cycles, or None while every one is and stays 0 (the open loop)."""
        start = np.array(self.shift_cycles)
        cap = self.settings.max_shift_cycles
        end = np.clip(start * math.exp(-cycles / self.settings.decay_cycles) + self._correction, -cap, cap)
        # an offset this small moves a hip by under a milliradian: snapped to 0, the leg is the
        # open loop's again, bit for bit, instead of approaching it for ever
        end[np.abs(end) < _NEGLIGIBLE_SHIFT_CYCLES] = 0.0
        self._correction = [0.0] * 4
        self.shift_cycles = end.tolist()
        if not start.any() and not end.any():
            return None
        # a touchdown's correction spread over the step, not a jump of the hip target
        fraction = np.arange(1, n_substeps + 1)[:, None] / n_substeps
        return start + (end - start) * fraction

    def update(self, contacts: Sequence[bool], phase_rad: float, cycle: float) -> None:
        """Take a control step's contacts, the oscillator phase then and the cycles since reset;
        the corrections they call for apply over the next step."""
        s = self.settings
        observer = self.touchdowns
        observer.last_error_cycles = [math.nan] * 4
        observer.update(contacts, phase_rad, cycle)
        for leg, moves in enumerate(LEG_FEEDBACK_LEGS[s.legs]):
            error = observer.last_error_cycles[leg]
            if not moves or not math.isfinite(error) or abs(error) > s.touchdowns.max_error_cycles:
                continue
            beyond = error - min(s.deadband_cycles, max(-s.deadband_cycles, error))
            self._correction[leg] += s.gain * beyond
