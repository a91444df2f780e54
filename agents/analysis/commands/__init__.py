"""The agents' commands of ``cpgquad`` that study trained runs (registered in pyproject.toml's
``cpgquad.commands``)."""
