"""Measure the body through each gait: spring-mass frequencies, swing clearance, hip lag, load split.

    python scripts/diagnose_gaits.py                       # the shipped mappings
    python scripts/diagnose_gaits.py --mapping-yaml old.yaml --gaits trot bound

Prints a markdown table (and writes it as CSV with --out) of cpg_env.lab.diagnostics' figures, one
row per gait, with the gait's tuned mapping and frequency from the mapping file.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from cpg_env.batch.tables import Column, from_row, markdown_table, write_csv
from cpg_env.core.gaits import gait_names
from cpg_env.core.mapping import MAPPING_FILE, load_mapping
from cpg_env.lab.diagnostics import diagnosis_row, gait_body, stance


def main(argv: Sequence[str] | None = None) -> int:
    """Diagnose, print, write."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--gaits", nargs="+", choices=gait_names(), default=list(gait_names()))
    p.add_argument("--mapping-yaml", type=Path, default=MAPPING_FILE, help="where the mappings come from")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episode-s", type=float, default=10.0)
    p.add_argument("--xml", default="ghostdog.xml", help="MJCF (a bare name is looked up in cpg_env/assets)")
    p.add_argument("--out", type=Path, help="write the rows to this CSV")
    args = p.parse_args(argv)
    rows = []
    for gait in args.gaits:
        tuned = load_mapping(gait, args.mapping_yaml)
        frequency_hz = tuned.frequency_hz_or_default
        body = gait_body(
            gait, tuned.mapping, frequency_hz, seed=args.seed, episode_s=args.episode_s, xml_file=args.xml
        )
        rows.append(diagnosis_row(body, stance(tuned.mapping, args.xml)))
    columns = [Column(key, from_row(lambda row, key=key: str(row[key]))) for key in rows[0]]
    print(markdown_table(rows, columns))
    if args.out is not None:
        write_csv(rows, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
