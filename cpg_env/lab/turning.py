"""Why the gallops cover no ground: an entrained gallop turns in circles on this body.

A gallop is a bound whose left and right feet land apart: in the rotary gallop (LF 0, LH 0.4,
RH 0.5, RF 0.9) RF lands 0.1 cycle before LF and LH 0.1 before RH; in the transverse gallop
(LF 0, LH 0.5, RH 0.6, RF 0.1) LF leads the front pair and LH the hind pair. On a body whose hips
only swing fore and aft, a foot that is down alone pushes its side of the body: the leading front
foot brakes its side and the leading hind foot drives its side. In the rotary gallop the two
leaders are diagonal (RF and LH), so both turn the body the same way; in the transverse gallop
they are on the same side and partly cancel. Two measurements show it:

* :func:`split_tasks`: a gait's set run on the bound's table with its pairs split by 0, 0.025, ...
  0.1 cycle, in the rotary or the transverse order (0.1 is the gallop's own table);
* :func:`trim_tasks`: a gait's set with the left/right steering trim
  (:attr:`cpg_env.core.mapping.HipMapping.left_right_offset_rad`) swept.

:func:`turn_episode` scores one such episode (speed along x, turns of the torso, the footfall
verdict); ``scripts/diagnose_turning.py`` prints them.

The same episodes answer a question about the diagonal walk, the other slow gait: do its hind feet
follow their hips or the body? :func:`delay_tasks` runs a gait's table with another gait's set and
its hind delay swept (``scripts/diagnose_walks.py``): on the lateral walk's set the diagonal walk's
hind feet land half a cycle off its table, in the lateral walk's order, whatever the delay.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from cpg_env.core.gaits import Gait, phase_table, resolve_gait
from cpg_env.core.mapping import HipMapping, TunedGait
from cpg_env.lab.baselines import CPGBaseline
from cpg_env.lab.evaluation import evaluate

SplitOrder = Literal["rotary", "transverse"]
SPLIT_ORDERS: tuple[str, ...] = ("rotary", "transverse")


def split_bound(order: SplitOrder, split: float) -> Gait:
    """The bound (front pair together, hind pair half a cycle later) with each pair's left and
    right footfalls ``split`` cycle apart, led as in the rotary gallop (RF before LF, LH before
    RH) or the transverse gallop (LF before RF, LH before RH). ``split`` 0.1 is that gallop's
    table, 0 the bound's."""
    if order not in SPLIT_ORDERS:
        raise ValueError(f"order must be one of {SPLIT_ORDERS}, got {order!r}")
    if not 0.0 <= split < 0.5:
        raise ValueError(f"split must lie in [0, 0.5) cycle, got {split!r}")
    if order == "rotary":
        phases = {"LF": 0.0, "LH": 0.5 - split, "RH": 0.5, "RF": (1.0 - split) % 1.0}
    else:
        phases = {"LF": 0.0, "LH": 0.5, "RH": 0.5 + split, "RF": split}
    return phase_table(phases, name=f"bound split {split:g} ({order})")


@dataclass(frozen=True)
class TurnTask:
    """One open-loop episode: a table, the set that runs it, and what was varied."""

    label: str
    gait: Gait
    mapping: HipMapping
    frequency_hz: float
    seed: int
    episode_s: float = 20.0
    split: float = float("nan")
    """The footfall split of :func:`split_bound` (nan: the gait's own table)."""


def turn_episode(task: TurnTask) -> dict[str, Any]:
    """Score one episode: x-speed, how far the torso turned, and the footfall figures."""
    env_kwargs = {
        "gait": task.gait,
        "mapping": task.mapping,
        "frequency_hz": task.frequency_hz,
        "time_limit_s": task.episode_s,
    }
    (row,) = evaluate(CPGBaseline(), env_kwargs, n_episodes=1, seeds=[task.seed]).rows
    return (
        {
            "label": task.label,
            "split": task.split,
            "trim_rad": task.mapping.left_right_offset_rad,
            "hind_delay_cycles": task.mapping.hind_delay_cycles,
            "seed": task.seed,
        }
        | {k: row[k] for k in ("mean_speed_m_s", "heading_change_turns", "entrained", "fell")}
        | {f"lag_error_{leg}": row[f"lag_error_{leg}"] for leg in ("LH", "RH", "RF")}
        | {f"touchdowns_per_cycle_{leg}": row[f"touchdowns_per_cycle_{leg}"] for leg in ("LH", "RH")}
    )


def split_tasks(
    tuned: TunedGait,
    set_name: str,
    order: SplitOrder,
    splits: Sequence[float],
    seeds: Sequence[int],
    episode_s: float = 20.0,
) -> list[TurnTask]:
    """``tuned`` (named ``set_name``) on the bound split by each of ``splits`` in ``order``."""
    return [
        TurnTask(
            f"{set_name}'s set, {order} split",
            split_bound(order, split),
            tuned.mapping,
            tuned.frequency_hz_or_default,
            seed,
            episode_s,
            split,
        )
        for split in splits
        for seed in seeds
    ]


def trim_tasks(
    gait: str, tuned: TunedGait, trims: Sequence[float], seeds: Sequence[int], episode_s: float = 20.0
) -> list[TurnTask]:
    """``gait``'s table and ``tuned`` set with its steering trim set to each of ``trims``."""
    return _swept(f"{gait}, trimmed", gait, tuned, "left_right_offset_rad", trims, seeds, episode_s)


def delay_tasks(
    gait: str,
    tuned: TunedGait,
    set_name: str,
    delays: Sequence[float],
    seeds: Sequence[int],
    episode_s: float = 20.0,
) -> list[TurnTask]:
    """``gait``'s table run by ``tuned`` (named ``set_name``) with its hind delay set to each of
    ``delays``: if the hind feet followed their hips, their footfalls would move with it."""
    return _swept(f"{gait} on {set_name}'s set", gait, tuned, "hind_delay_cycles", delays, seeds, episode_s)


def _swept(
    label: str,
    gait: str,
    tuned: TunedGait,
    field: str,
    values: Sequence[float],
    seeds: Sequence[int],
    episode_s: float,
) -> list[TurnTask]:
    """``gait``'s table run by ``tuned`` with one HipMapping ``field`` set to each of ``values``."""
    return [
        TurnTask(
            label,
            resolve_gait(gait),
            dataclasses.replace(tuned.mapping, **{field: float(value)}),
            tuned.frequency_hz_or_default,
            seed,
            episode_s,
        )
        for value in values
        for seed in seeds
    ]


__all__ = [
    "SPLIT_ORDERS",
    "TurnTask",
    "delay_tasks",
    "split_bound",
    "split_tasks",
    "trim_tasks",
    "turn_episode",
]
