"""Sphinx extension of the CPGQuad docs: pages generated from the code, not copied from it.

Directives (used in the Markdown pages):

- ``cpgquad-docstring OBJECT`` (option ``:section: NAME``): a docstring written in Markdown, or one
  ``## NAME`` section of it (the env's class docstring is the env's reference, in Gymnasium's
  sections);
- ``cpgquad-fields CLASS``: a dataclass's fields, each with its default and its field docstring;
- ``cpgquad-info-keys``: the keys of ``info`` after a reset and a step of a real env, in both
  action modes, with each value's type;
- ``cpgquad-gait GAIT``: a gait's gallery page: its clip, table, source, benchmark rows, tuned
  mapping and footfall diagram.

The API pages are autodoc's; :func:`rst_safe_docstring` lets autodoc read the docstrings that are
written in Markdown (tables, ``##`` sections, ``|x|``) without warnings.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from pathlib import Path
from typing import Any, ClassVar

import yaml
from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util.docutils import SphinxDirective

DOCS = Path(__file__).resolve().parents[1]
REPO = DOCS.parent
BENCHMARK_MD = DOCS / "gallery" / "benchmark" / "benchmark.md"
"""The committed output of the gallery's benchmark run (see docs/gallery/README.md)."""
CLIPS = DOCS / "gallery" / "clips"
FIGURES = DOCS / "figures"

_ROLE = re.compile(r":(?:py:)?(class|func|meth|mod|attr|data|obj|exc):`([^`]+)`")
_SECTION = re.compile(r"^## (.+)$")
_TABLE_RULE = re.compile(r"^\|?\s*:?-{3,}")


def import_object(path: str) -> Any:
    """The object a dotted path names (a module, or an attribute of one)."""
    module_name, _, rest = path.partition(":")
    if rest:
        obj: Any = importlib.import_module(module_name)
        attrs = rest.split(".")
    else:
        parts = path.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:i]))
            except ModuleNotFoundError:
                continue
            attrs = parts[i:]
            break
        else:
            raise ValueError(f"no module in {path!r}")
    for attr in attrs:
        obj = getattr(obj, attr)
    return obj


def markdown_roles(text: str) -> str:
    """RST cross-reference roles (``:class:`X```) as MyST's (``{class}`X```)."""
    return _ROLE.sub(r"{\1}`\2`", text)


def docstring_sections(doc: str) -> dict[str, str]:
    """A Markdown docstring split at its ``## NAME`` lines: name -> text ("" is the part before the first)."""
    sections: dict[str, list[str]] = {"": []}
    current = ""
    for line in doc.splitlines():
        match = _SECTION.match(line)
        if match:
            current = match.group(1).strip()
            sections[current] = []
        else:
            sections[current].append(line)
    return {name: "\n".join(lines).strip() for name, lines in sections.items()}


def _parse_markdown(directive: SphinxDirective, text: str) -> list[nodes.Node]:
    """Markdown text parsed in place (a MyST page's nested parse is MyST's)."""
    container = nodes.container()
    directive.state.nested_parse(StringList(text.splitlines(), directive.get_source_info()[0]), 0, container)
    return container.children


class DocstringDirective(SphinxDirective):
    """An object's Markdown docstring, or one of its ``## `` sections."""

    required_arguments = 1
    option_spec: ClassVar[dict[str, Any]] = {"section": directives.unchanged_required}

    def run(self) -> list[nodes.Node]:
        obj = import_object(self.arguments[0])
        sections = docstring_sections(inspect.getdoc(obj) or "")
        name = self.options.get("section", "")
        if name not in sections:
            raise self.error(
                f"{self.arguments[0]}'s docstring has no section {name!r}; its sections: "
                f"{', '.join(repr(s) for s in sections if s)}"
            )
        return _parse_markdown(self, markdown_roles(sections[name]))


def _one_line(text: str) -> str:
    """A docstring as one Markdown table cell."""
    return markdown_roles(" ".join(text.split())).replace("|", "\\|")


def field_rows(cls: type) -> list[tuple[str, str, str, str]]:
    """(name, type, default, docstring) of each field of a dataclass, the docstrings read from its source."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        analyzer = ModuleAnalyzer.for_module(klass.__module__)
        for (scope, name), lines in analyzer.find_attr_docs().items():
            if scope == klass.__qualname__:
                docs[name] = "\n".join(lines)
    rows = []
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = repr(f.default_factory())
        else:
            default = "(required)"
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        rows.append((f.name, kind, default, docs.get(f.name, "")))
    return rows


class FieldsDirective(SphinxDirective):
    """A table of a dataclass's fields: name, type, default and field docstring."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        cls = import_object(self.arguments[0])
        if not dataclasses.is_dataclass(cls):
            raise self.error(f"{self.arguments[0]} is not a dataclass")
        rows = field_rows(cls)
        undocumented = [name for name, _, _, doc in rows if not doc]
        if undocumented:
            raise self.error(f"{self.arguments[0]} has fields without a docstring: {', '.join(undocumented)}")
        # name and type share a cell, so that the meaning keeps most of the page's width
        lines = ["| field: type | default | meaning |", "|---|---|---|"]
        for name, kind, default, doc in rows:
            cell = default if len(default) <= 24 else default[:21] + "..."
            lines.append(f"| `{name}`: `{_one_line(kind)}` | `{_one_line(cell)}` | {_one_line(doc)} |")
        return _parse_markdown(self, "\n".join(lines))


def info_keys() -> list[tuple[str, str, str, str]]:
    """(key, type in residual mode, after reset / step in residual mode, in direct mode) for every
    ``info`` key of a real ``CPGQuad-v0`` after a reset and one zero-action step."""
    import gymnasium as gym
    import numpy as np

    import cpg_env  # noqa: F401

    seen: dict[str, dict[str, Any]] = {}
    for mode in ("residual", "direct"):
        env = gym.make("CPGQuad-v0", action_mode=mode, disable_env_checker=True)
        _, reset_info = env.reset(seed=0)
        _, _, _, _, step_info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        env.close()
        for when, info in (("reset", reset_info), ("step", step_info)):
            for key, value in info.items():
                seen.setdefault(key, {})[f"{mode}/{when}"] = value

    def kind(value: Any) -> str:
        if isinstance(value, np.ndarray):
            return f"ndarray {value.dtype} {tuple(value.shape)}"
        if isinstance(value, dict):
            # a long list of keys would squeeze the meanings: the meaning names them
            return "dict (" + ", ".join(value) + ")" if len(value) <= 4 else f"dict of {len(value)} fields"
        return type(value).__name__

    rows = []
    for key, found in seen.items():
        example = found.get("residual/step", found.get("residual/reset", found.get("direct/step")))
        when = [w for w in ("reset", "step") if f"residual/{w}" in found]
        modes = [m for m in ("residual", "direct") if any(k.startswith(m) for k in found)]
        rows.append((key, kind(example), ", ".join(when) or "–", ", ".join(modes)))
    return rows


def table_column(text: str) -> dict[str, str]:
    """A Markdown table's first column -> its second, past the header and rule rows."""
    rows = [_cells(line) for line in text.splitlines() if line.strip().startswith("|")]
    return {cells[0]: cells[1] for cells in rows[2:] if len(cells) >= 2}


class InfoKeysDirective(SphinxDirective):
    """The ``info`` keys of a real env, as a table, each with its meaning from
    :data:`cpg_env.core.info_keys.INFO_KEYS`; a key the env returns that it leaves out, or one it
    describes that the env no longer returns, is an error. The perturbation and terrain keys follow."""

    def run(self) -> list[nodes.Node]:
        from cpg_env.core.info_keys import INFO_KEYS, PERTURBATION_INFO_KEYS

        rows = info_keys()
        returned = [key for key, *_ in rows]
        undescribed = [key for key in returned if key not in INFO_KEYS]
        gone = [key for key in INFO_KEYS if key not in returned]
        if undescribed or gone:
            raise self.error(
                f"INFO_KEYS and the env's info disagree: not described {undescribed}, "
                f"described but not returned {gone}"
            )
        lines = [
            "``reset`` and ``step`` return these keys (``step`` adds the reward terms and the step's motion):",
            "",
            "| key | meaning | type | returned by |",
            "|---|---|---|---|",
        ]
        for key, kind, when, modes in rows:
            where = f"{when}; {'both modes' if modes == 'residual, direct' else modes + ' only'}"
            lines.append(f"| `{key}` | {_one_line(INFO_KEYS[key])} | {_one_line(kind)} | {where} |")
        lines += ["", "With perturbations or terrain on, also:", "", "| key | meaning |", "|---|---|"]
        lines += [f"| `{key}` | {_one_line(text)} |" for key, text in PERTURBATION_INFO_KEYS.items()]
        return _parse_markdown(self, "\n".join(lines))


def benchmark_rows(gait: str) -> tuple[list[str], list[str]]:
    """The committed benchmark table's header lines and its rows for ``gait`` (cells as the benchmark wrote them)."""
    lines = BENCHMARK_MD.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| gait | agent |"))
    header = lines[start : start + 2]
    rows = [line for line in lines[start + 2 :] if line.startswith(f"| {gait} |")]
    return header, rows


def _cells(row: str) -> list[str]:
    """A Markdown table row's cells, stripped."""
    return [cell.strip() for cell in row.strip().strip("|").split("|")]


def benchmark_setting() -> str:
    """The committed benchmark's first paragraph: its seeds, episode length and definitions."""
    lines = BENCHMARK_MD.read_text().splitlines()
    return next(line for line in lines[1:] if line.strip())


class GaitDirective(SphinxDirective):
    """One gait's gallery page."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        from cpg_env.core.gaits import GAITS_FILE, LEGS, gait_names, resolve_gait
        from cpg_env.core.mapping import MAPPING_FILE

        gait = self.arguments[0]
        if gait not in gait_names():
            raise self.error(f"unknown gait {gait!r}; the gaits: {', '.join(gait_names())}")
        table = resolve_gait(gait)
        raw = yaml.safe_load(GAITS_FILE.read_text())["gaits"][gait]
        clip = CLIPS / f"{gait}_cpg.gif"
        figure = FIGURES / f"gait_{gait}.png"
        for path in (clip, figure):
            if not path.is_file():
                raise self.error(f"{gait}'s page needs {path.relative_to(REPO)}, which is missing")
        page = Path(self.env.doc2path(self.env.docname)).parent
        rel = lambda p: Path(_relpath(p, page)).as_posix()  # noqa: E731

        md = [
            f"![{gait}: the hand-tuned CPG, seed 2000, 4-7 s]({rel(clip)})",
            "",
            "*The hand-tuned CPG (zero residual) on its tuned mapping, seconds 4-7 of seed 2000, "
            "made by `python -m agents.analysis.gallery` ([](../gallery-how.md)).*",
            "",
            "## Footfall table",
            "",
            "Each leg's touchdown lags LF's by this fraction of a cycle "
            "(`cpg_env/configs/gaits.yaml`, whose header gives the sources in full):",
            "",
            "| " + " | ".join(LEGS) + " |",
            "|" + "---|" * len(LEGS),
            "| " + " | ".join(f"{table.as_dict()[leg]:g}" for leg in LEGS) + " |",
            "",
            f"Source: {raw.get('source', '–')}; speed class: {raw.get('speed_class', '–')}"
            + (
                f"; every foot down at least {raw['min_duty']:g} of the cycle (`min_duty`)"
                if "min_duty" in raw
                else ""
            )
            + ".",
            "",
            "```yaml",
            f"{gait}:",
            *(f"  {key}: {_yaml_value(value)}" for key, value in raw.items()),
            "```",
            "",
        ]
        mapping = dict(yaml.safe_load(MAPPING_FILE.read_text()).get("gaits", {}).get(gait) or {})
        figures = mapping.pop("figures", {}) or {}
        if mapping:
            command = figures.get("command")
            md += [
                "## Tuned mapping",
                "",
                "The hip mapping and frequency the CPG runs this gait with (`cpg_env/configs/mapping.yaml`, "
                "see [Tune a mapping](../tutorials/tune-mapping.md)):",
                "",
                "```yaml",
                f"{gait}:",
                *(f"  {key}: {_yaml_value(value)}" for key, value in mapping.items()),
                "```",
                "",
                *([f"Found by `{command}`.", ""] if command else []),
            ]
        header, rows = benchmark_rows(gait)
        columns = _cells(header[0])
        by_agent = {cells[1]: cells for cells in map(_cells, rows)}
        if "cpg" not in by_agent:
            raise self.error(f"{BENCHMARK_MD.relative_to(REPO)} has no cpg row for {gait}")
        summary = (
            f"The hand-tuned CPG: {by_agent['cpg'][2]} m/s, entrained on {by_agent['cpg'][5]} seeds, "
            f"{by_agent['cpg'][4]} fell."
        )
        if "pretrained" in by_agent:
            summary += (
                f" The shipped residual policy beside it: {by_agent['pretrained'][2]} m/s, entrained on "
                f"{by_agent['pretrained'][5]} seeds, {by_agent['pretrained'][4]} fell."
            )
        else:
            summary += " No residual policy is shipped for this gait."
        md[3:3] = ["", summary + f" (From [the benchmark](#gait-{gait}-benchmark) below.)"]
        agents = list(by_agent)
        # one row per measure, one column per agent: the benchmark's cells, unchanged
        transposed = [
            "| " + " | ".join(["measure", *agents]) + " |",
            "|" + "---|" * (len(agents) + 1),
            *(
                "| " + " | ".join([columns[i], *(by_agent[a][i] for a in agents)]) + " |"
                for i in range(2, len(columns))
            ),
        ]
        md += [
            f"(gait-{gait}-benchmark)=",
            "## Speed and footfall fidelity",
            "",
            "From the committed benchmark run (`python -m cpg_env benchmark --full --pretrained`): "
            "`cpg` is the hand-tuned CPG, `sine` the procedural sine table and `pretrained` the "
            "shipped residual PPO policy, where one is shipped. " + benchmark_setting(),
            "",
            *transposed,
            "",
            "## Footfall diagram",
            "",
            f"![{gait} footfalls]({rel(figure)})",
            "",
            "Black bars are stance, the dotted lines the CPG's cycle starts, and the red ticks where the "
            "table puts each footfall; in an entrained gait every bar starts at a tick. The rows are the "
            "sine table, the CPG and (where shipped) the residual policy, first acceptance seed "
            "([How a gait is measured](../measuring.md)).",
        ]
        return _parse_markdown(self, "\n".join(md))


def _relpath(path: Path, start: Path) -> str:
    import os

    return os.path.relpath(path, start)


def _yaml_value(value: Any) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_yaml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


# --- autodoc: Markdown in docstrings, read as reStructuredText without warnings ---------------


def _markdown_table_to_rst(rows: list[str], indent: str) -> list[str]:
    cells = [[c.strip() for c in row.strip().strip("|").split("|")] for row in rows]
    header, body = cells[0], [c for c in cells[2:]]
    out = [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
    for row in [header, *body]:
        for j, cell in enumerate(row):
            out.append(f"{indent}   {'* -' if j == 0 else '  -'} {cell or '..'}")
    return [*out, ""]


def _opens_example(out: list[str], indent: int) -> bool:
    """Whether a line indented by ``indent`` after ``out`` starts an indented block under a plain
    paragraph (not a list item, field, directive or literal block's opener)."""
    if not out or out[-1].strip():
        return False
    previous = next((line for line in reversed(out) if line.strip()), "")
    text = previous.lstrip()
    if len(previous) - len(text) >= indent or text.endswith("::") or text.startswith(("..", ":", "|")):
        return False
    return not re.match(r"^([-*+]|\d+[.)]|#\.)\s", text)


def rst_safe_docstring(lines: list[str]) -> list[str]:
    """A docstring's lines with its Markdown made reStructuredText: ``## X`` as a rubric, pipe
    tables as list-tables, and other ``|`` (absolute values, alternatives) escaped, outside
    literal blocks."""
    out: list[str] = []
    i, literal_indent = 0, None
    while i < len(lines):
        line = lines[i]
        stripped = line.lstrip()
        indent = line[: len(line) - len(stripped)]
        if literal_indent is not None:
            if stripped and len(indent) <= literal_indent:
                literal_indent = None
            else:
                out.append(line)
                i += 1
                continue
        if stripped.startswith("|") and i + 1 < len(lines) and _TABLE_RULE.match(lines[i + 1].strip()):
            j = i
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                j += 1
            if out and out[-1].strip():
                out.append("")
            out += _markdown_table_to_rst([row.replace("\\|", "/") for row in lines[i:j]], indent)
            i = j
            continue
        if stripped and indent and _opens_example(out, len(indent)):
            # an indented example after plain prose (no "::"): a literal block, as its author meant
            out += ["::", ""]
            literal_indent = 0
            continue
        match = _SECTION.match(stripped)
        if match:
            out += [f"{indent}.. rubric:: {match.group(1).strip()}", ""]
            i += 1
            continue
        if "|" in line and not stripped.startswith(".."):
            line = re.sub(r"(?<!\\)\|", r"\\|", line)
        out.append(line)
        if stripped.endswith("::"):
            literal_indent = len(indent)
        i += 1
    return out


def _process_docstring(app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = rst_safe_docstring(lines)


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the directives and the docstring hook."""
    app.add_directive("cpgquad-docstring", DocstringDirective)
    app.add_directive("cpgquad-fields", FieldsDirective)
    app.add_directive("cpgquad-info-keys", InfoKeysDirective)
    app.add_directive("cpgquad-gait", GaitDirective)
    app.connect("autodoc-process-docstring", _process_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
