"""Running and scoring episodes: the one episode loop (``rollout``), the baselines, footfall
fidelity and the other metrics, evaluation over seeds, the gait benchmark, gait transitions,
parameter sweeps and diagnostics of the body through a gait.

Imports ``core`` and ``batch``; never ``tuning`` or ``viz`` (see tests/test_layout.py).
"""
