"""Running and scoring episodes: the one episode loop (``rollout``), the baselines, footfall
fidelity and the other metrics, evaluation over seeds, the gait benchmark, gait transitions,
parameter sweeps, diagnostics of the body through a gait, and the robustness benchmark with its
kick recovery and the posture bound on what a residual can do against kicks.

Imports ``core`` and ``batch``; never ``tuning`` or ``viz`` (see tests/test_layout.py).
"""
