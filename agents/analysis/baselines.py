"""The open-loop baselines, for ``agents`` users: they live in :mod:`cpg_env.lab.baselines`, below the
agents, so that the env package's tuner and sweeps run the same agent without importing ``agents``."""

from cpg_env.lab.baselines import RESIDUAL_ACTION_DIM, CPGBaseline, SineBaseline, ZeroResidual

__all__ = ["RESIDUAL_ACTION_DIM", "CPGBaseline", "SineBaseline", "ZeroResidual"]
