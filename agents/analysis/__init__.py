"""What studies trained runs: learning curves, the residual-against-baselines comparison, the
checkpoint curve, their report and figures, the gait-weight trade-off, what a residual learned,
the multi-gait comparison and the shipped policies' videos.

Imports the rest of ``agents`` and ``cpg_env``; nothing outside it imports it but scripts and
other analysis modules (see tests/test_layout.py).
"""
