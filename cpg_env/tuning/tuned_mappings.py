"""Writing cpg_env/configs/mapping.yaml: a tuned set as an entry with the figures behind it, and the merge
of new entries into the file (:func:`cpg_env.core.mapping.load_mapping` reads it back).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cpg_env.core.gaits import check_gaits, gait_names
from cpg_env.core.mapping import SHARED_KEY, HipMapping
from cpg_env.core.yaml_loader import read_yaml_file
from cpg_env.tuning.objective import OBJECTIVE_KIND
from cpg_env.tuning.tuner import TunedSet, TuningResult

YAML_HEADER = """\
# CPG output -> hip angle mapping: hip_i = offset_i + scale_i * y_i (the seed's "scaling/H,
# offset/H"), set front and hind. Angles in radians; a positive angle swings the foot forward.
# hind.delay_cycles is how much later in its hip cycle a hind foot lands than a front one; the CPG's
# chains are given the gait table's lags less it, so that the footfalls follow the table.
# left_right.offset_rad (only where it is not 0) is added to the left hips' offsets and taken from
# the right ones': the trim that stops a gait whose left and right feet land apart from turning.
# left_right.scale_frac multiplies the left hips' scales by (1 + it) and the right ones' by (1 - it);
# diagonal.offset_rad and diagonal.scale_frac do the same for LF and RH against LH and RF. With them
# every leg has its own offset and scale (cpg_env.core.mapping.HipMapping).
#
# `shared` is the one set used for every gait without its own entry (a gait switch brings its own);
# `gaits` holds per-gait sets with their tuned frequency_hz. Written by scripts/tune_mapping.py:
# each entry's `figures` are the open-loop gait's validation on seeds the search never saw
# (speed = distance / time survived, mean ± std over seeds; entrained_seeds = seeds on which every
# leg lands once per CPG cycle, phase-locked, at the table's lag (cpg_env.lab.metrics.footfall_fidelity),
# without a fall and, in the walks, with every duty >= 0.5; per-leg lists are LF LH RH RF means over
# seeds; accepted = >= 4 of 5 seeds entrained; fast_seeds = seeds at >= 0.3 m/s for the whole episode;
# heading_change_turns = how far each seed's torso turned, in turns, + to the left).
# Each entry's figures.command names the run that produced it: with --keep-better, a later run
# replaces an entry only if its search scored higher under the same objective (search seeds only).
"""


def entry_for(result: TuningResult, validation: Mapping[str, Any] | None, command: str) -> dict[str, Any]:
    """One mapping.yaml entry: the mapping, its frequency and the figures (validation's) behind it."""
    figures: dict[str, Any] = {
        "search": {
            "method": result.method,
            "seed": result.seed,
            "restarts": result.restarts,
            "evaluations": result.n_evaluations,
            "search_seeds": list(result.objective_settings.seeds),
            "episode_s": result.objective_settings.episode_s,
            "objective_kind": OBJECTIVE_KIND,
            "generator": result.objective_settings.env_kwargs.get("generator", "cpg"),
            "objective": round(result.objective, 4),
            "start_objective": round(result.start_objective, 4),
        },
    }
    if validation is not None:
        figures["validation"] = dict(validation)
    figures["command"] = command
    return result.mapping.to_config() | {"frequency_hz": result.frequency_hz, "figures": figures}


def write_mapping_yaml(
    path: str | Path,
    gait_entries: Mapping[str, Mapping[str, Any]],
    shared_entry: Mapping[str, Any] | None = None,
    keep_better: bool = False,
) -> Path:
    """Merge entries into ``path`` (keeping gaits and the shared set not given), and write it.

    With ``keep_better``, an existing entry stays if its search scored higher under the same
    objective (same search seeds, episode length and penalties): several searches then add up
    to a best-of, chosen on the search seeds only, never on the validation seeds.
    """
    path = Path(path)
    existing = read_yaml_file(path, "mapping file") if path.is_file() else None
    existing = existing or {}
    old_gaits = dict(existing.get("gaits") or {})

    def chosen(old: Mapping[str, Any] | None, new: Mapping[str, Any]) -> dict[str, Any]:
        return dict(old) if keep_better and old is not None and _search_beats(old, new) else dict(new)

    shared = (
        chosen(existing.get(SHARED_KEY), shared_entry)
        if shared_entry is not None
        else existing.get(SHARED_KEY, HipMapping().to_config())
    )
    gaits = old_gaits | {g: chosen(old_gaits.get(g), e) for g, e in gait_entries.items()}
    if gaits:
        check_gaits(list(gaits))  # the loader refuses an entry no gait would use: never write one
    order = [g for g in gait_names() if g in gaits]
    document = {SHARED_KEY: shared, "gaits": {g: gaits[g] for g in order}}
    path.parent.mkdir(parents=True, exist_ok=True)
    body = yaml.safe_dump(_plain(document), sort_keys=False, default_flow_style=None, width=110)
    # Every env reset reads mapping.yaml: replace it in one step so no reader sees half a file.
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(YAML_HEADER + body)
    os.replace(partial, path)
    return path


SEARCH_IDENTITY: tuple[str, ...] = ("search_seeds", "episode_s", "objective_kind", "generator")
"""What two searches must share for their objectives to be compared."""
_IDENTITY_DEFAULTS = {"generator": "cpg"}
"""What an entry written before a key was recorded had (every earlier search tuned the plain CPG)."""


def _search_beats(old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    """Whether ``old``'s search objective is higher than ``new``'s, under the same objective."""
    old_search = (old.get("figures") or {}).get("search") or {}
    new_search = (new.get("figures") or {}).get("search") or {}
    if "objective" not in old_search or "objective" not in new_search:
        return False
    same = all(
        old_search.get(k, _IDENTITY_DEFAULTS.get(k)) == new_search.get(k, _IDENTITY_DEFAULTS.get(k))
        for k in SEARCH_IDENTITY
    )
    return same and float(old_search["objective"]) > float(new_search["objective"])


def _plain(value: Any) -> Any:
    """Numpy scalars and tuples as plain YAML-safe Python."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def shared_entry_for(tuned: TunedSet, command: str) -> dict[str, Any]:
    """The ``shared`` entry of mapping.yaml, with each gait's validation figures."""
    keep = ("speed_m_s_mean", "speed_m_s_std", "fell", "entrained_seeds", "fast_seeds", "accepted")
    first = tuned.validations[0]
    validation = {"validation_seeds": list(first.seeds), "episode_s": first.episode_s} | {
        v.gait: {k: v.figures()[k] for k in keep} for v in tuned.validations
    }
    return entry_for(tuned.result, validation, command)


__all__ = ["SEARCH_IDENTITY", "YAML_HEADER", "entry_for", "shared_entry_for", "write_mapping_yaml"]
