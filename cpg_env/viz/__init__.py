"""What a person looks at: footfall diagrams and figures, videos with their live footfall chart,
and Rerun recordings (with the ``RerunLogger`` wrapper).

Imports ``core`` and ``lab`` (see tests/test_layout.py). Figures and videos need the ``viz`` extra
(matplotlib, imageio), recordings the ``rerun`` extra; without one, what needs it names it.
"""
