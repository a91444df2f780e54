"""A gait switch's ramp: the CPG's chain lags and frequency moved linearly from the old gait's to
the new one's over a number of cycles (:class:`LagRamp`), through gaits whose lags are given
rather than derived from their phases (:class:`RampGait`). :class:`cpg_env.core.generators.CPGGenerator`
runs one at each switch of a schedule.
"""

from __future__ import annotations

from dataclasses import dataclass

from cpg_env.core.gaits import Gait


@dataclass(frozen=True)
class RampGait(Gait):
    """A gait part-way along a lag ramp: its chain lags are given, not derived from the phases.

    Rebuilding them from the phases with the wrap rule could turn a lag just above 0 into one just
    below 1 cycle by rounding, and a chain's time constant tan(phi / 4) / omega diverges there.
    """

    lags: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def chain_lags(self) -> tuple[float, float, float]:
        """The ramp's lags as they are."""
        return self.lags


@dataclass
class LagRamp:
    """Chain lags and frequency moving linearly from ``start`` and ``start_hz`` to ``target``'s
    lags and ``target_hz`` over ``cycles`` cycles of the rhythm.

    Linear within [0, 1) cycle, never across the wrap: a lag going from 0.9 to 0.1 sweeps down
    through 0.5 rather than through the singular full-cycle lag. The frequency moves linearly in
    time, so the ramp's cycles are its duration times the mean of the two frequencies.
    """

    start: tuple[float, float, float]
    target: Gait
    cycles: float
    start_hz: float
    target_hz: float
    elapsed_s: float = 0.0

    def __post_init__(self) -> None:
        self.duration_s = 2.0 * self.cycles / (self.start_hz + self.target_hz)

    def advance(self, duration_s: float) -> tuple[Gait, float]:
        """The gait and frequency to run the next ``duration_s`` with: those at the end of that interval."""
        self.elapsed_s += duration_s
        s = self.progress
        if s >= 1.0:
            return self.target, self.target_hz
        frequency_hz = (1.0 - s) * self.start_hz + s * self.target_hz
        lags = tuple((1.0 - s) * a + s * b for a, b in zip(self.start, self.target.chain_lags, strict=True))
        lh = lags[0]
        rh = (lh + lags[1]) % 1.0
        rf = (rh + lags[2]) % 1.0
        target = self.target
        phases = (0.0, lh, rh, rf)
        gait = RampGait(target.name, phases, target.min_duty, target.named, lags=lags)  # type: ignore[arg-type]
        return gait, frequency_hz

    @property
    def progress(self) -> float:
        """How far the ramp has got, in [0, 1]."""
        return min(self.elapsed_s / self.duration_s, 1.0)

    @property
    def done(self) -> bool:
        """Whether the lags have reached the target's."""
        return self.elapsed_s >= self.duration_s


__all__ = ["LagRamp", "RampGait"]
