"""The documentation: the site builds with warnings as errors, every Python code block of the docs
and the README runs, the README stays short and its links and images point at files, and every
gait has its gallery page and clip."""

import importlib.util
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cpg_env.core.gaits import gait_names

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
README = REPO / "README.md"
DOC_PAGES = sorted(
    p for p in DOCS.rglob("*.md") if not {"_build", "generated"} & set(p.relative_to(DOCS).parts)
)
MARKDOWN = [README, *DOC_PAGES]
DOCS_PACKAGES = ("sphinx", "furo", "myst_parser")
MISSING_DOCS_PACKAGES = [name for name in DOCS_PACKAGES if importlib.util.find_spec(name) is None]
NEEDS_DOCS_EXTRA = pytest.mark.skipif(
    bool(MISSING_DOCS_PACKAGES),
    reason=f"building the docs needs the docs extra (pip install -e '.[docs]'): {', '.join(MISSING_DOCS_PACKAGES)} missing",
)
FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>`{3,}|~{3,})(?P<info>.*)$")
NOT_RUN = re.compile(r"^<!-- not run: \S.* -->$")


def code_blocks(path: Path) -> list[tuple[int, str, str, str]]:
    """(line of the opening fence, info string, code, the line before the fence) of each fenced block."""
    lines = path.read_text().splitlines()
    blocks, i = [], 0
    while i < len(lines):
        match = FENCE.match(lines[i])
        if not match:
            i += 1
            continue
        indent, fence, info = match["indent"], match["fence"], match["info"].strip()
        before = next((line.strip() for line in reversed(lines[:i]) if line.strip()), "")
        body, j = [], i + 1
        while j < len(lines) and not re.match(rf"^\s*{re.escape(fence)}\s*$", lines[j]):
            body.append(lines[j][len(indent) :] if lines[j].startswith(indent) else lines[j])
            j += 1
        if j == len(lines):
            raise AssertionError(f"{path}:{i + 1}: a code fence that is never closed")
        blocks.append((i + 1, info, "\n".join(body), before))
        i = j + 1
    return blocks


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """The blocks a page runs: fences whose info string is exactly ``python``."""
    return [(line, code) for line, info, code, _ in code_blocks(path) if info == "python"]


PAGES_WITH_PYTHON = [p for p in MARKDOWN if python_blocks(p)]
RUNNER = textwrap.dedent(
    """
    import json, sys
    blocks = json.load(open(sys.argv[1]))
    namespace = {"__name__": "__main__"}
    for where, code in blocks:
        exec(compile(code, where, "exec"), namespace)
    """
)


def test_the_docs_have_python_blocks_to_run():
    names = {p.relative_to(REPO).as_posix() for p in PAGES_WITH_PYTHON}
    assert {"README.md", "docs/getting-started.md", "docs/tutorials/train-residual.md"} <= names


@pytest.mark.parametrize("page", PAGES_WITH_PYTHON, ids=lambda p: p.relative_to(REPO).as_posix())
def test_every_python_block_of_a_page_runs(page, tmp_path):
    # one process per page, its blocks in order in one namespace (a page's blocks build on each
    # other, as a reader runs them), in an empty folder so that files they write land there
    import json

    blocks = [(f"{page.relative_to(REPO)}:{line}", code) for line, code in python_blocks(page)]
    (tmp_path / "blocks.json").write_text(json.dumps(blocks))
    (tmp_path / "run.py").write_text(RUNNER)
    env = os.environ | {
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
        "MUJOCO_GL": "egl",
    }
    done = subprocess.run(
        [sys.executable, "run.py", "blocks.json"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, f"a code block of {page.relative_to(REPO)} failed:\n{done.stderr[-4000:]}"


def test_python_blocks_that_do_not_run_say_why():
    unexplained = [
        f"{page.relative_to(REPO)}:{line}"
        for page in MARKDOWN
        for line, info, _, before in code_blocks(page)
        if info.startswith("{code-block}") and "python" in info and not NOT_RUN.match(before)
    ]
    assert not unexplained, (
        f"python blocks written not to run, without '<!-- not run: why -->' above: {unexplained}"
    )


def test_code_blocks_name_their_language():
    # a bare fence would be neither run nor marked as not run: it must say what it holds
    bare = [
        f"{page.relative_to(REPO)}:{line}"
        for page in MARKDOWN
        for line, info, code, _ in code_blocks(page)
        if not info and re.search(r"^\s*(import |from \w+ import |print\()", code, re.M)
    ]
    assert not bare, f"Python written in fences without a language (so never run): {bare}"


def test_code_blocks_finds_python_and_skips_the_rest(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "text\n\n```python\nx = 1\n```\n\n```bash\nls\n```\n\n<!-- not run: needs a GPU -->\n"
        "```{code-block} python\nslow()\n```\n\n- item\n\n  ```python\n  y = 2\n  ```\n"
    )
    assert python_blocks(page) == [(3, "x = 1"), (18, "y = 2")]
    marked = [before for _, info, _, before in code_blocks(page) if info.startswith("{code-block}")]
    assert marked == ["<!-- not run: needs a GPU -->"]
    assert NOT_RUN.match(marked[0])


def test_readme_is_at_most_200_lines():
    n = len(README.read_text().splitlines())
    assert n <= 200, f"README.md has {n} lines; the limit is 200 (the rest belongs in docs/)"


def test_readme_opens_with_the_two_commands():
    # CI runs the second; the first is the install and the main job
    text = README.read_text()
    commands = (
        "```bash\n"
        "# 1. install (CPU torch first), then run the main job: the gait benchmark on its quick default\n"
        'python3 -m pip install torch==2.13.0 && python3 -m pip install -e ".[test]" && python3 -m cpg_env benchmark --quick\n'
        "# 2. run the tests\n"
        "python3 -m pytest -q\n"
        "```\n"
    )
    assert commands in text
    assert text.index(commands) < text.index("\n## "), "the two commands come before the first section"


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def relative_targets(path: Path) -> list[str]:
    """The relative link and image targets of a Markdown file, outside code blocks (no URLs, no anchors)."""
    text = path.read_text()
    for _, _, code, _ in code_blocks(path):
        text = text.replace(code, "")
    targets = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        targets.append(target.split("#", 1)[0])
    return targets


def test_readme_links_and_images_point_at_files():
    targets = relative_targets(README)
    assert "docs/gallery/clips/trot_cpg.gif" in targets and "docs/getting-started.md" in targets
    broken = [t for t in targets if not (REPO / t).exists()]
    assert not broken, f"README.md links to files that do not exist: {broken}"


def test_relative_targets_sees_a_broken_link(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](page.md) ![img](missing.png) [web](https://example.org) [here](#top)\n```\n[x](in_code.md)\n```\n"
    )
    assert relative_targets(page) == ["page.md", "missing.png"]


def test_every_gait_has_a_gallery_page_with_its_clip():
    pages = {p.stem for p in (DOCS / "gaits").glob("*.md")} - {"index"}
    assert pages == set(gait_names())
    for gait in gait_names():
        text = (DOCS / "gaits" / f"{gait}.md").read_text()
        assert f"```{{cpgquad-gait}} {gait}\n" in text, f"docs/gaits/{gait}.md does not show {gait}"
        assert (DOCS / "gallery" / "clips" / f"{gait}_cpg.gif").is_file()
        assert f"({gait}.md)" in (DOCS / "gaits" / "index.md").read_text()


def test_gallery_clips_are_small_looping_gifs():
    from PIL import Image

    clips = sorted((DOCS / "gallery" / "clips").glob("*.gif"))
    assert clips
    for clip in clips:
        assert clip.stat().st_size <= 500_000, (
            f"{clip.name} is {clip.stat().st_size} bytes (at most 500 kB each)"
        )
        with Image.open(clip) as image:
            assert image.info.get("loop") == 0, f"{clip.name} does not loop forever"
            assert image.size == (240, 180)
            assert 36 <= image.n_frames <= 50, f"{clip.name}: {image.n_frames} frames (3-4 s at 12.5 fps)"
            assert image.info["duration"] == 80
    total = sum(p.stat().st_size for p in (DOCS / "gallery").rglob("*") if p.is_file())
    assert total < 5_000_000, f"docs/gallery holds {total} bytes (keep it under 5 MB)"


def test_env_page_shows_every_section_of_the_env_docstring():
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        pytest.importorskip("sphinx", reason="the docs extension needs sphinx (pip install -e '.[docs]')")
        from cpgquad_docs import docstring_sections
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    import inspect

    from cpg_env.core.env import CPGQuadEnv

    shown = set(re.findall(r"^:section: (.+)$", (DOCS / "env.md").read_text(), re.M))
    sections = set(docstring_sections(inspect.getdoc(CPGQuadEnv))) - {""}
    assert sections == shown, (
        f"docs/env.md misses {sections - shown}, or shows sections that are gone: {shown - sections}"
    )


@NEEDS_DOCS_EXTRA
def test_rst_safe_docstring_reads_markdown_as_restructuredtext():
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from cpgquad_docs import rst_safe_docstring
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    lines = [
        "Power sum |tau * qdot|.",
        "",
        "## Action Space",
        "| index | meaning |",
        "|---|---|",
        "| 0-3 | offsets |",
        "",
        "Run it::",
        "",
        "    a | b",
        "",
        "Or this:",
        "",
        "    for x in y; do",
        "        echo $x",
        "    done",
    ]
    out = rst_safe_docstring(lines)
    assert out[0] == "Power sum \\|tau * qdot\\|."
    assert ".. rubric:: Action Space" in out
    table = out[out.index(".. list-table::") :]
    assert table[1:6] == ["   :header-rows: 1", "", "   * - index", "     - meaning", "   * - 0-3"]
    assert "    a | b" in out, "a literal block is left as written"
    assert out[out.index("Or this:") + 2] == "::", "an indented example after prose becomes a literal block"


@NEEDS_DOCS_EXTRA
def test_site_builds_without_warnings(tmp_path):
    # -E: read every page again, so that no cached page hides a warning; -W: warnings are errors
    done = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-b", "html", "-d", str(tmp_path / "doctrees"),
         str(DOCS), str(tmp_path / "html")],
        cwd=REPO, env=os.environ | {"MUJOCO_GL": "egl"}, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    output = done.stdout + done.stderr
    warnings = [line for line in output.splitlines() if "WARNING" in line or "ERROR" in line]
    assert done.returncode == 0 and not warnings, "the docs build warned:\n" + "\n".join(
        warnings or [output[-3000:]]
    )
    html = tmp_path / "html"
    for page in ["index", "env", "getting-started", "measuring", *(f"gaits/{g}" for g in gait_names())]:
        assert (html / f"{page}.html").is_file(), f"{page}.html was not built"
    env_page = (html / "env.html").read_text()
    for key in ("reward_forward", "termination_reason", "oscillator_phase", "time_limit_s", "max_offset_rad"):
        assert key in env_page, f"the env page does not show {key}"
    trot = (html / "gaits" / "trot.html").read_text()
    assert "trot_cpg.gif" in trot and "gait_trot.png" in trot and "0.808 ± 0.010" in trot
    # every module has an API page, but the old names that are other modules under new names
    shims = {"cpg_env.env", "cpg_env.zoo", "cpg_env.zoo.policy"}
    modules = (
        {
            ".".join(p.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")
            for package in ("cpg_env", "agents")
            for p in (REPO / package).rglob("*.py")
            if p.name != "__main__.py"
        }
        - shims
        - {"cpg_env"}
    )
    missing = sorted(m for m in modules if not (html / "api" / "generated" / f"{m}.html").is_file())
    assert not missing, f"modules without an API page: {missing}"


@NEEDS_DOCS_EXTRA
def test_every_info_key_of_a_real_env_is_described_in_info_keys():
    from cpg_env.core.info_keys import INFO_KEYS

    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from cpgquad_docs import info_keys
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    returned = [key for key, *_ in info_keys()]
    assert sorted(INFO_KEYS) == sorted(returned)
    assert all(INFO_KEYS[key] for key in returned), "every key has a meaning"
    assert {"reward_gait", "termination_reason", "oscillator_phase", "mechanical_power_w"} <= set(returned)


def test_the_perturbation_info_keys_are_the_ones_a_perturbed_env_adds():
    import gymnasium as gym

    from cpg_env.core.info_keys import INFO_KEYS, PERTURBATION_INFO_KEYS

    env = gym.make(
        "CPGQuad-v0",
        pushes={"interval_s": 1.0, "size_m_s": 0.1},
        body={"mass_scale": [0.9, 1.1]},
        terrain={"kind": "rough"},
        disable_env_checker=True,
    )
    _, info = env.reset(seed=0)
    env.close()
    assert sorted(set(info) - set(INFO_KEYS)) == sorted(PERTURBATION_INFO_KEYS)
