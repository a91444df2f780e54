"""The ``cpgquad`` command (also ``python -m cpg_env``): one entry point whose subcommands the
installed packages contribute.

    cpgquad benchmark --quick
    cpgquad train --gait trot
    cpgquad --help                 # the subcommands, one line each; cpgquad X --help: X's flags

Each subcommand is an entry point of the group ``cpgquad.commands`` (pyproject.toml's
``[project.entry-points."cpgquad.commands"]``), a ``main(argv) -> int``. So ``cpg_env`` reaches the
commands of ``agents`` (training, evaluation) without importing it, and a package of one's own can
add commands the same way. A plain checkout, which has no installed metadata, reads the group
from its own pyproject.toml.
"""

from __future__ import annotations

import ast
import importlib.metadata
import importlib.util
import re
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

DISTRIBUTION = "cpgquad"
COMMAND_GROUP = "cpgquad.commands"
CHECKOUT_PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"
"""The checkout's pyproject.toml (only there when cpg_env is run from a source tree)."""


@dataclass(frozen=True)
class Registered:
    """One entry point of a group: its name and the ``module:attribute`` it names (for a command,
    its ``main(argv) -> int``)."""

    name: str
    target: str

    @property
    def module(self) -> str:
        """The module that holds the command's ``main``."""
        return self.target.partition(":")[0]

    def load(self) -> Any:
        """What the entry point names (importing its module)."""
        module, _, attribute = self.target.partition(":")
        function = importlib.import_module(module)
        for part in attribute.split("."):
            function = getattr(function, part)
        return function

    def summary(self) -> str:
        """The first line of the module's docstring, read without importing the module
        (so ``--help`` neither waits for torch nor fails where an extra is missing)."""
        try:
            spec = importlib.util.find_spec(self.module)
        except ImportError as err:
            return f"(unavailable: {err})"
        if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
            return f"(unavailable: no module {self.module})"
        docstring = ast.get_docstring(ast.parse(Path(spec.origin).read_text(encoding="utf-8"))) or ""
        # the first line, less a closing aside such as "(also cpgquad-train, ...)"
        first = re.sub(r"\s*\([^()]*\)?[.:]?$", "", docstring.strip().split("\n")[0])
        return first.rstrip(".:,") or self.target


def _pyproject_table(path: Path) -> dict:
    """The parsed pyproject.toml at ``path`` (empty where it is absent or names another project)."""
    if not path.is_file():
        return {}
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            return {}
    table = tomllib.loads(path.read_text(encoding="utf-8"))
    return table if table.get("project", {}).get("name") == DISTRIBUTION else {}


def registered(group: str) -> dict[str, Registered]:
    """Name -> entry point of ``group``, sorted by name: the installed distributions' entry points,
    and, when running from a checkout, its pyproject.toml's (which win: they are the code that runs)."""
    found = {ep.name: Registered(ep.name, ep.value) for ep in importlib.metadata.entry_points(group=group)}
    checkout = _pyproject_table(CHECKOUT_PYPROJECT).get("project", {}).get("entry-points", {}).get(group, {})
    found |= {name: Registered(name, target) for name, target in checkout.items()}
    return dict(sorted(found.items()))


def commands() -> dict[str, Registered]:
    """Name -> subcommand of ``cpgquad`` (the group ``cpgquad.commands``)."""
    return registered(COMMAND_GROUP)


def version() -> str:
    """The installed ``cpgquad`` version; in a checkout that is not installed, its pyproject.toml's."""
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return str(_pyproject_table(CHECKOUT_PYPROJECT).get("project", {}).get("version", "0+unknown"))


def invoked_as(default: Sequence[str]) -> list[str]:
    """The command line that ran the current command, without its arguments (for the
    ``command.txt`` a command writes): ``cpgquad tune`` under this CLI, ``python <script>`` for a
    script, else ``default``."""
    program = sys.argv[0] if sys.argv else ""
    if program.startswith(("cpgquad ", "python -m cpg_env ")):
        return shlex.split(program)
    if program.endswith(".py") and Path(program).parent.name == "scripts":
        return ["python", f"scripts/{Path(program).name}"]
    return list(default)


def _usage(prog: str, found: dict[str, Registered]) -> str:
    """``cpgquad --help``: the usage line and one line per command."""
    width = max((len(name) for name in found), default=0)
    lines = [
        f"usage: {prog} [--version] [--help] COMMAND [ARGS ...]",
        "",
        "CPGQuad: a CPG-driven quadruped in MuJoCo and Gymnasium. Commands:",
        "",
        *(f"  {name:<{width}}  {command.summary()}" for name, command in found.items()),
        "",
        f"'{prog} COMMAND --help' lists a command's flags.",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None, prog: str = "cpgquad") -> int:
    """Run the subcommand named first in ``argv`` with the rest; returns its exit code (2: no such
    command)."""
    args = list(sys.argv[1:] if argv is None else argv)
    found = commands()
    if not args or args[0] in ("-h", "--help"):
        print(_usage(prog, found))
        return 0 if args else 2
    if args[0] == "--version":
        print(f"{prog} {version()}")
        return 0
    name, rest = args[0], args[1:]
    if name not in found:
        # none: neither installed metadata nor a readable checkout pyproject.toml (Python 3.10 needs tomli)
        valid = ", ".join(found) or f"none: no entry points in the group {COMMAND_GROUP} (pip install -e .)"
        print(f"{prog}: error: unknown command {name!r}; the commands are: {valid}", file=sys.stderr)
        return 2
    return run_command(found[name], rest, prog)


def run_command(command: Registered, argv: Sequence[str], prog: str = "cpgquad") -> int:
    """Run ``command`` with ``argv``; returns its exit code (1, naming the module, where the
    command needs a package that is not installed: an extra the install left out)."""
    try:
        run = command.load()
    except ModuleNotFoundError as err:
        print(
            f"{prog} {command.name}: needs the module {err.name!r}, which is not installed here "
            f"({command.target}); install the cpgquad extra that provides it",
            file=sys.stderr,
        )
        return 1
    # the command's argparse takes its prog from argv[0], and command.txt records it (invoked_as)
    sys.argv = [f"{prog} {command.name}", *argv]
    code = run(list(argv))
    return 0 if code is None else int(code)
