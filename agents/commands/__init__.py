"""The agents' commands of ``cpgquad`` that train (registered in pyproject.toml's ``cpgquad.commands``)."""
