"""The env package's commands of ``cpgquad`` (registered in pyproject.toml's ``cpgquad.commands``):
each a ``main(argv) -> int`` that parses its flags, calls the library and writes its outputs."""
