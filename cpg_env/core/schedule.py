"""A reset's options: the gait, the frequency, a schedule of switches at given times of the episode,
and the episode's perturbations (``pushes``, ``body``: :mod:`cpg_env.core.perturbations` checks them)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from cpg_env.core.checks import real_number
from cpg_env.core.env_config import check_frequency
from cpg_env.core.gaits import Gait, resolve_gait

RESET_OPTIONS: tuple[str, ...] = ("gait", "frequency_hz", "schedule", "pushes", "body", "terrain")


def check_reset_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """``reset``'s options as a dict, or a ValueError naming the bad ones and the valid keys."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(
            f"reset options must be a mapping such as {{'gait': 'trot'}}, got {options!r}; "
            f"valid keys are {list(RESET_OPTIONS)}"
        )
    options = dict(options or {})
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset options {unknown}; valid options are {list(RESET_OPTIONS)}")
    return options


@dataclass(frozen=True)
class ScheduleEntry:
    """At ``time_s``, switch to ``gait`` and/or ``frequency_hz`` (None keeps the current one)."""

    time_s: float
    gait: Gait | None = None
    frequency_hz: float | None = None


def parse_schedule(schedule: Sequence[Mapping[str, Any]]) -> tuple[ScheduleEntry, ...]:
    """Validate ``[{"time_s": 5, "gait": "trot", "frequency_hz": 1.5}, ...]`` (times increasing)."""
    # a dict or a string would otherwise be iterated as its keys or its characters
    if isinstance(schedule, str | bytes | Mapping) or not isinstance(schedule, Sequence):
        raise ValueError(
            "schedule must be a list of mappings such as [{'time_s': 5, 'gait': 'pace'}], got "
            f"{type(schedule).__name__} {schedule!r}"
        )
    entries, last = [], -math.inf
    valid = ("time_s", "gait", "frequency_hz")
    for item in schedule:
        if not isinstance(item, Mapping) or "time_s" not in item:
            raise ValueError(
                f"schedule entry {item!r} must be a mapping with time_s and gait and/or frequency_hz"
            )
        unknown = sorted(set(item) - set(valid))
        if unknown:
            raise ValueError(f"schedule entry {item!r}: unknown keys {unknown}; valid keys are {list(valid)}")
        time_s = real_number(f"schedule entry {item!r}: time_s", item["time_s"], "a number of seconds")
        if not (math.isfinite(time_s) and time_s > last and time_s >= 0.0):
            raise ValueError(
                f"schedule times must be finite, >= 0 and increasing, got {time_s!r} after {last!r}"
            )
        last = time_s
        gait = resolve_gait(item["gait"]) if item.get("gait") is not None else None
        frequency = item.get("frequency_hz")
        frequency = check_frequency(frequency) if frequency is not None else None
        if gait is None and frequency is None:
            raise ValueError(
                f"schedule entry {item!r} switches nothing: give it a gait and/or a frequency_hz"
            )
        entries.append(ScheduleEntry(time_s, gait, frequency))
    return tuple(entries)


__all__ = ["RESET_OPTIONS", "ScheduleEntry", "check_reset_options", "parse_schedule"]
