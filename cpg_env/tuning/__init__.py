"""Tuning the hip mapping for speed subject to entrainment: the search space, the objective, the
optimisers, the run and its validation (``tuner``), the tuned sets in mapping.yaml, and the summaries.

Imports ``core``, ``lab`` and ``batch`` (see tests/test_layout.py). Needs the ``tuning`` extra (tyro
builds the tuner's command line): ``pip install "cpgquad[tuning]"``.
"""
