"""Reproduce the seed's CPG figures as PNGs.

    python scripts/plot_cpg.py --out results/cpg

Writes ``oscillator.png`` (phase plane y0-y1 and y0(t) for two values of g),
``single_neuron.png`` (one phase-shift neuron asked for 60 degrees) and ``gaits.png`` (the four
leg outputs of every gait).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cpg_env.core import cpg
from cpg_env.core.gaits import LEGS, gait_names, phase_vector


def plot_oscillator(out: Path, g_values: tuple[float, float], r0: float, duration_s: float) -> Path:
    """Phase plane and y0(t) from the cold start, one column per g (the seed's figure)."""
    fig, axes = plt.subplots(2, len(g_values), figsize=(5 * len(g_values), 8))
    for column, g in enumerate(g_values):
        t, y = cpg.simulate("trot", duration_s, 0.002, g=g, r0=r0, start="cold")
        axes[0, column].plot(y[:, 0], y[:, 1], lw=1)
        axes[0, column].add_patch(plt.Circle((0, 0), r0, fill=False, ls="--", color="gray"))
        axes[0, column].set(
            aspect="equal", xlabel="y0", ylabel="y1", title=f"phase plane, g = {g}, r0 = {r0}"
        )
        axes[1, column].plot(t, y[:, 0], lw=1)
        axes[1, column].axhline(r0, ls="--", color="gray")
        axes[1, column].set(xlabel="t (s)", ylabel="y0", title=f"y0(t), g = {g}")
    fig.tight_layout()
    path = out / "oscillator.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_single_neuron(out: Path, phase_deg: float = 60.0, frequency_hz: float = 1.0) -> Path:
    """A single neuron, tau = tan(phi)/omega, k = sqrt(1 + tau^2 omega^2), driven by a sine."""
    omega = 2 * math.pi * frequency_hz
    tau = math.tan(math.radians(phase_deg)) / omega
    k = math.sqrt(1 + (tau * omega) ** 2)
    t = np.linspace(0.0, 4.0 / frequency_hz, 4001)
    u = np.sin(omega * t)
    # closed form from rest: steady sine plus the decaying homogeneous part
    steady = np.sin(omega * t - math.radians(phase_deg))
    y = steady - steady[0] * np.exp(-t / tau)
    lags, amplitude = cpg.measure_lags(
        t[t > 2 / frequency_hz], np.column_stack([u, y])[t > 2 / frequency_hz], frequency_hz
    )
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, u, color="red", label="input I = sin(wt)")
    ax.plot(
        t, y, color="green", label=f"output y (measured lag {lags[1] * 360:.2f} deg, gain {amplitude[1]:.4f})"
    )
    ax.set(
        xlabel="t (s)",
        title=f"single phase-shift neuron asked for {phase_deg:g} deg: tau = {tau:.4f} s, k = {k:.4f}",
    )
    ax.legend(loc="lower right")
    fig.tight_layout()
    path = out / "single_neuron.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_gaits(out: Path, duration_s: float, frequency_hz: float, start: str) -> Path:
    """The four leg outputs of every gait, with the target table in the title."""
    names = gait_names()
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 1.7 * len(names)), sharex=True)
    for ax, name in zip(axes, names, strict=True):
        t, y = cpg.simulate(name, duration_s, 0.002, frequency_hz=frequency_hz, start=start)
        for leg, neuron in zip(LEGS, cpg.LEG_NEURONS, strict=True):
            ax.plot(t, y[:, neuron], lw=1, label=leg)
        table = ", ".join(f"{leg} {p:g}" for leg, p in zip(LEGS, phase_vector(name), strict=True))
        ax.set_title(f"{name}: {table}", fontsize=9, loc="left")
        ax.set_ylabel("y")
    axes[0].legend(ncol=4, fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    path = out / "gaits.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> list[Path]:
    """Parse arguments and write the three figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/cpg"), help="output folder")
    parser.add_argument("--g", type=float, nargs=2, default=(5.0, 1.0), help="the two values of g")
    parser.add_argument("--r0", type=float, default=1.5, help="limit-cycle radius for the oscillator figure")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds per figure")
    parser.add_argument("--frequency-hz", type=float, default=1.0)
    parser.add_argument(
        "--start", choices=cpg.START_NAMES, default="settled", help="start state of the gait figure"
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    paths = [
        plot_oscillator(args.out, tuple(args.g), args.r0, args.duration),
        plot_single_neuron(args.out),
        plot_gaits(args.out, args.duration, args.frequency_hz, args.start),
    ]
    for path in paths:
        print(f"wrote {path}")
    return paths


if __name__ == "__main__":
    main()
