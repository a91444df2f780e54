"""What a person looks at: footfall diagrams and figures, videos with their live footfall chart,
and Rerun recordings (with the ``RerunLogger`` wrapper).

Imports ``core`` and ``lab`` (see tests/test_layout.py).
"""
