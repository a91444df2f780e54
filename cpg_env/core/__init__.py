"""The env and its parts: gait tables, the seed's CPG, rhythm generators, the hip mapping, the
GhostDog's physics, the settings, the gait-keeping reward, ``CPGQuadEnv`` and its native vector env.

Imports nothing of cpg_env outside ``core`` (see tests/test_layout.py).
"""
