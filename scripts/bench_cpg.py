"""Benchmark: advance the CPG by one 20 ms control step with outputs at 1 ms substeps.

    python scripts/bench_cpg.py [--seconds 5] [--zero-lag exact seed]

For every gait, runs the same job (cold start, ``--seconds`` of control steps) with the exact
discretisation and with scipy RK45 (the seed's rkf45) at rtol 1e-8, atol 1e-10, and prints the
time per control step, their ratio, and each one's max leg-output error against a Radau
reference (rtol 1e-12). It also times ``simulate()`` doing the same job in bulk.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cpg_env.core import cpg
from cpg_env.core.gaits import gait_names


def run_stepper(
    net: cpg.CPG, n_steps: int, control_dt: float, n_substeps: int, repeats: int
) -> tuple[np.ndarray, float]:
    """Leg outputs at every substep of ``n_steps`` control steps, and the best wall time of ``repeats``.

    Best-of-N because the machine is shared: the minimum is the run least disturbed by others.
    """
    best = math.inf
    for _ in range(repeats):
        net.reset("cold")
        out = np.empty((n_steps * n_substeps, 4))
        start = time.perf_counter()
        for step in range(n_steps):
            out[step * n_substeps : (step + 1) * n_substeps] = net.advance(control_dt, n_substeps)
        best = min(best, time.perf_counter() - start)
    return out, best


def bench_gait(
    gait: str, seconds: float, zero_lag: cpg.ZeroLagMode, control_dt: float, substep: float, repeats: int
) -> dict:
    """Time and error of both methods on one gait."""
    n_substeps = round(control_dt / substep)
    n_steps = round(seconds / control_dt)
    _, reference = cpg.simulate(
        gait, seconds, substep, start="cold", zero_lag=zero_lag, method="radau", rtol=1e-12, atol=1e-14
    )
    reference = reference[1:, list(cpg.LEG_NEURONS)]
    exact_out, exact_s = run_stepper(
        cpg.CPG(gait, zero_lag=zero_lag), n_steps, control_dt, n_substeps, repeats
    )
    rk_out, rk_s = run_stepper(
        cpg.CPG(gait, zero_lag=zero_lag, method="rk45", rtol=1e-8, atol=1e-10),
        n_steps,
        control_dt,
        n_substeps,
        repeats,
    )
    bulk_s = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        cpg.simulate(gait, seconds, substep, start="cold", zero_lag=zero_lag)
        bulk_s = min(bulk_s, time.perf_counter() - start)
    return {
        "gait": gait,
        "exact_us_per_step": 1e6 * exact_s / n_steps,
        "rk45_us_per_step": 1e6 * rk_s / n_steps,
        "speedup": rk_s / exact_s,
        "exact_err": float(np.abs(exact_out - reference).max()),
        "rk45_err": float(np.abs(rk_out - reference).max()),
        "bulk_vs_stepper": exact_s / bulk_s,
    }


def main(argv: list[str] | None = None) -> list[dict]:
    """Run the benchmark and print one table per zero-lag mode."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per gait")
    parser.add_argument("--zero-lag", nargs="+", choices=cpg.ZERO_LAG_MODES, default=list(cpg.ZERO_LAG_MODES))
    parser.add_argument("--gaits", nargs="+", default=list(gait_names()))
    parser.add_argument("--control-dt", type=float, default=0.02)
    parser.add_argument("--substep", type=float, default=0.001)
    parser.add_argument("--repeats", type=int, default=5, help="best of this many timings per method")
    args = parser.parse_args(argv)
    rows = []
    for mode in args.zero_lag:
        print(
            f"\nzero_lag={mode!r}: one {args.control_dt * 1e3:g} ms control step, outputs every {args.substep * 1e3:g} ms, {args.seconds:g} s from a cold start"
        )
        print(
            f"{'gait':18s} {'exact us/step':>13s} {'RK45 us/step':>13s} {'speedup':>9s} {'exact err':>10s} {'RK45 err':>10s} {'stepper/bulk':>13s}"
        )
        for gait in args.gaits:
            row = bench_gait(gait, args.seconds, mode, args.control_dt, args.substep, args.repeats) | {
                "zero_lag": mode
            }
            rows.append(row)
            print(
                f"{gait:18s} {row['exact_us_per_step']:13.1f} {row['rk45_us_per_step']:13.1f} {row['speedup']:8.0f}x "
                f"{row['exact_err']:10.1e} {row['rk45_err']:10.1e} {row['bulk_vs_stepper']:12.1f}x"
            )
    print("\ngait switches: cycles until every leg is within 1e-3 r0 of its new settled output")
    print("(worst over all nine starting gaits and 8 switch phases; exact zero lag, 1 Hz)")
    for second in args.gaits:
        cycles = [
            cpg.switch_settling_cycles(first, second, substeps_per_cycle=100)
            for first in args.gaits
            if first != second
        ]
        print(f"  to {second:18s} worst {max(cycles):5.2f}   median {float(np.median(cycles)):5.2f}")
    worst = min(rows, key=lambda r: r["speedup"])
    print(
        f"\nslowest speedup: {worst['speedup']:.0f}x ({worst['gait']}, zero_lag={worst['zero_lag']}); "
        f"largest exact error: {max(r['exact_err'] for r in rows):.1e}; "
        "stepper time / bulk simulate() time for the same job: "
        f"{min(r['bulk_vs_stepper'] for r in rows):.1f}x to {max(r['bulk_vs_stepper'] for r in rows):.1f}x"
        " (above 1: bulk is faster)"
    )
    return rows


if __name__ == "__main__":
    main()
