"""Batch execution and results tables: one task map (serial, a process pool or Ray) and the
columns and formats every results table is written with.

A leaf: imports nothing else of cpg_env (see tests/test_layout.py).
"""
