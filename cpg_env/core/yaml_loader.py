"""The one way the project reads YAML (gaits.yaml, mapping.yaml, training configs, the zoo's
hyperparameters): PyYAML's safe loader, with two changes and errors that name the file.

- A key written twice in one mapping is an error naming the key and both lines. PyYAML keeps
  the last value without a word, so a pasted second ``trot:`` entry would silently replace the
  first.
- Floats are read as YAML 1.2 writes them: ``1.5e4``, ``1e-3`` and ``.5E3`` are floats. PyYAML
  follows YAML 1.1, which needs a dot and a signed exponent (``1.5e+4``), and reads the others as
  strings, which then fail far from the file as "expected a number, got '1.5e4'".

Everything else is YAML 1.1 as PyYAML reads it (``yes``/``no`` are booleans).
"""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import Any

import yaml

_MERGE_TAG = "tag:yaml.org,2002:merge"


class YAMLFileError(ValueError):
    """A YAML file that cannot be read: its message names the file and what is wrong where."""


class ProjectLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and reads YAML 1.2 floats (module docstring)."""

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict[Any, Any]:
        """A mapping, unless one of its keys is written twice (a ``<<`` merge may override)."""
        if isinstance(node, yaml.MappingNode):
            first_seen: dict[Any, yaml.Mark] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = first_seen.setdefault(key, key_node.start_mark)
                except TypeError:  # an unhashable key: the base class says so
                    continue
                if first is not key_node.start_mark:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"found duplicate key {key!r} (first at line {first.line + 1}); YAML would keep "
                        "only the last value, so give each key once",
                        key_node.start_mark,
                    )
        return super().construct_mapping(node, deep=deep)


# YAML 1.2's floats with an exponent that YAML 1.1's resolver misses (no dot, or an unsigned
# exponent); the dotted, signed ones, .inf and .nan are already floats
ProjectLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def parse_yaml(text: str, path: str | Path, what: str = "YAML file") -> Any:
    """``text`` (read from ``path``) as Python objects; a YAMLFileError says ``{what} {path} is
    not valid YAML: ...`` with the line, for bad syntax and for a duplicate key."""
    stream = io.StringIO(text)
    stream.name = str(path)  # so the error's marks name the file, not "<file>"
    try:
        return yaml.load(stream, Loader=ProjectLoader)  # a SafeLoader: no arbitrary objects
    except yaml.YAMLError as error:
        raise YAMLFileError(f"{what} {path} is not valid YAML: {error}") from error


def read_yaml_file(path: str | Path, what: str = "YAML file") -> Any:
    """The YAML file at ``path`` as Python objects (see :func:`parse_yaml`); a missing file is a
    FileNotFoundError naming it."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path} not found") from None
    return parse_yaml(text, path, what)


__all__ = ["ProjectLoader", "YAMLFileError", "parse_yaml", "read_yaml_file"]
