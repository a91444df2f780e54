"""Honest dependencies: the base install is the env alone, and an extra that is missing is named.

The base-install tests run a fresh Python in which the optional packages cannot be imported (a
meta-path finder refuses them, as a venv without them would), then make the env, run an episode and
the benchmark there, and call what needs an extra. ``.ci/wheel_check.sh`` does the same from a
real venv with the wheel installed without extras.
"""

import ast
import functools
import importlib.metadata
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cpg_env.core.extras import EXTRAS, install_hint, require, require_installed

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

REPO = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
OPTIONAL = (
    "torch",
    "stable_baselines3",
    "tensorboard",
    "tqdm",
    "matplotlib",
    "imageio",
    "imageio_ffmpeg",
    "rerun",
    "tyro",
    "ray",
    "rl_zoo3",
)
"""Top-level modules of every extra's packages (what the base install must do without)."""

BASE_INSTALL_RUN = textwrap.dedent(
    """
    import importlib.abc, json, sys

    OPTIONAL = set(sys.argv[1].split(","))

    class NotInstalled(importlib.abc.MetaPathFinder):
        # as in a venv without the extras: importing any of them fails
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in OPTIONAL:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    sys.meta_path.insert(0, NotInstalled())
    report = {}

    def attempt(key, call):
        try:
            call()
            report[key] = "ok"
        except ModuleNotFoundError as error:
            report[key] = f"ModuleNotFoundError: {error}"

    import gymnasium as gym
    import numpy as np

    import cpg_env

    env = gym.make(cpg_env.ENV_ID)
    obs, info = env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    steps, terminated, truncated, finite = 0, False, False, True
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(zero)
        steps += 1
        finite = finite and bool(np.all(np.isfinite(obs)) and np.isfinite(reward))
    env.close()
    report["episode"] = {"steps": steps, "truncated": bool(truncated), "finite": finite}

    from cpg_env.lab.baselines import CPGBaseline
    from cpg_env.lab.benchmark import run_benchmark

    result = run_benchmark([CPGBaseline()], ["trot"], [0], episode_s=2.0)
    report["benchmark_rows"] = [
        {key: row[key] for key in ("gait", "mean_speed_m_s", "energy_j", "steps")} for row in result.rows
    ]

    # modules that need an extra only in the functions that use it import on the base install
    import cpg_env.viz.plots
    import cpg_env.viz.video

    episodes = {"cpg": result.episodes[("cpg", "trot")]}
    attempt("gait_diagram", lambda: cpg_env.viz.plots.gait_diagram(episodes, "trot"))
    attempt("import cpg_env.viz.rerun_log", lambda: __import__("cpg_env.viz.rerun_log"))
    attempt("import cpg_env.tuning.tuner", lambda: __import__("cpg_env.tuning.tuner"))
    attempt("import agents", lambda: __import__("agents"))
    # the main job from the command line: without --no-plots it stops before any episode, naming viz
    import os, tempfile
    from cpg_env.commands import benchmark as command

    quick = ["--quick", "--gaits", "trot", "--seeds", "1", "--episode-s", "1", "--workers", "1"]
    out = tempfile.mkdtemp()
    attempt("cli_benchmark_no_plots", lambda: command.main([*quick, "--no-plots", "--out", out]))
    report["cli_benchmark_files"] = sorted(os.listdir(out))
    attempt("cli_benchmark_figures", lambda: command.main([*quick, "--out", tempfile.mkdtemp()]))
    report["optional_imported"] = sorted(
        {name.split(".")[0] for name in sys.modules} & OPTIONAL
    )
    print(json.dumps(report))
    """
)


@pytest.fixture(scope="module")
def base_install() -> dict:
    """What a fresh Python without any extra's packages reports (see BASE_INSTALL_RUN)."""
    process = subprocess.run(
        [sys.executable, "-c", BASE_INSTALL_RUN, ",".join(OPTIONAL)],
        cwd=REPO,
        env=os.environ | {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert process.returncode == 0, process.stderr[-4000:]
    return json.loads(process.stdout.strip().splitlines()[-1])


def test_the_env_runs_a_whole_episode_without_any_extra(base_install):
    assert base_install["episode"] == {"steps": 1000, "truncated": True, "finite": True}
    assert base_install["optional_imported"] == []


def test_the_benchmark_runs_without_any_extra(base_install):
    # the same episode, bit for bit, as on this full install (JSON carries floats exactly)
    from cpg_env.lab.baselines import CPGBaseline
    from cpg_env.lab.benchmark import run_benchmark

    [full] = run_benchmark([CPGBaseline()], ["trot"], [0], episode_s=2.0).rows
    [row] = base_install["benchmark_rows"]
    assert row == {key: full[key] for key in row}
    assert row["gait"] == "trot" and row["steps"] == 100 and row["mean_speed_m_s"] > 0.3


def test_the_benchmark_command_runs_without_any_extra_and_names_viz_for_its_figures(base_install):
    assert base_install["cli_benchmark_no_plots"] == "ok"
    assert {"benchmark.csv", "benchmark.md"} <= set(base_install["cli_benchmark_files"])
    assert not any(name.endswith(".png") for name in base_install["cli_benchmark_files"])
    assert "matplotlib" in base_install["cli_benchmark_figures"]
    assert 'pip install "cpgquad[viz]"' in base_install["cli_benchmark_figures"]
    assert "--no-plots" in base_install["cli_benchmark_figures"]


def test_a_figure_without_matplotlib_names_the_viz_extra(base_install):
    assert re.fullmatch(
        r'ModuleNotFoundError: drawing a figure needs matplotlib, .*: pip install "cpgquad\[viz\]"',
        base_install["gait_diagram"],
    )


@pytest.mark.parametrize(
    ("what", "package", "extra"),
    [
        ("import cpg_env.viz.rerun_log", "rerun", "rerun"),
        ("import cpg_env.tuning.tuner", "tyro", "tuning"),
        ("import agents", "torch", "rl"),
    ],
)
def test_a_part_without_its_extra_names_the_extra(base_install, what, package, extra):
    message = base_install[what]
    assert message.startswith("ModuleNotFoundError: ") and f"needs {package}," in message
    assert message.endswith(f'pip install "cpgquad[{extra}]"')


def test_require_returns_the_module_that_is_installed():
    assert require("json", extra="viz") is json


def test_require_names_the_extra_of_a_missing_module():
    with pytest.raises(
        ModuleNotFoundError,
        match=r'^making a movie needs no_such_module_xyz, .*: pip install "cpgquad\[viz\]"$',
    ) as caught:
        require("no_such_module_xyz.sub", extra="viz", needed_by="making a movie")
    assert caught.value.name == "no_such_module_xyz"


def test_require_keeps_the_error_of_a_broken_dependency_of_an_installed_package(tmp_path, monkeypatch):
    # the package is there but imports something absent: that is no missing extra, and says so itself
    (tmp_path / "half_installed_pkg").mkdir()
    (tmp_path / "half_installed_pkg" / "__init__.py").write_text("import no_such_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError, match=r"^No module named 'no_such_dependency_xyz'$"):
        require("half_installed_pkg", extra="viz")


def test_an_unknown_extra_is_refused_naming_the_extras():
    with pytest.raises(ValueError, match=r"unknown extra 'vis'; the extras are rl, viz, rerun, .*all"):
        require("json", extra="vis")
    with pytest.raises(ValueError, match=r"unknown extra 'gpu'"):
        install_hint("gpu")


def test_require_installed_names_the_extra_without_importing():
    require_installed("json", "email.mime", extra="rl", needed_by="x")
    with pytest.raises(
        ModuleNotFoundError, match=r'^training needs no_such_pkg_xyz, .*: pip install "cpgquad\[rl\]"$'
    ):
        require_installed("json", "no_such_pkg_xyz.sub", extra="rl", needed_by="training")


def requirement_name(requirement: str) -> str:
    """The normalised distribution name of a requirement string (``Rerun_SDK>=0.18`` -> ``rerun-sdk``)."""
    return re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.-]+", requirement).group()).lower()


def extra_requirements(extra: str) -> set[str]:
    """The distributions ``extra`` brings, with the extras it names of this project followed."""
    names = set()
    for requirement in PYPROJECT["project"]["optional-dependencies"][extra]:
        if requirement_name(requirement) == "cpgquad":
            for included in re.search(r"\[(.*)\]", requirement).group(1).split(","):
                names |= extra_requirements(included.strip())
        else:
            names.add(requirement_name(requirement))
    return names


def test_the_extras_named_in_the_code_are_pyprojects():
    assert set(EXTRAS) == set(PYPROJECT["project"]["optional-dependencies"])
    every = set().union(*(extra_requirements(e) for e in EXTRAS if e not in ("all", "test", "docs")))
    assert extra_requirements("all") == every


def test_the_base_install_is_mujoco_gymnasium_numpy_scipy_pyyaml():
    base = {requirement_name(r) for r in PYPROJECT["project"]["dependencies"]}
    assert base == {"mujoco", "gymnasium", "numpy", "scipy", "pyyaml"}


def third_party_imports(path: Path, *, in_functions: bool) -> set[str]:
    """The top-level modules outside the project and the standard library that ``path`` imports
    (at module level, or anywhere with ``in_functions``)."""
    tree = ast.parse(path.read_text())
    nodes = ast.walk(tree) if in_functions else iter(tree.body)
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found - set(sys.stdlib_module_names) - {"cpg_env", "agents", "__future__"}


@functools.cache
def installed_distributions() -> dict[str, list[str]]:
    """Top-level module -> the installed distributions providing it (a scan of every install)."""
    return importlib.metadata.packages_distributions()


def distributions_of(module: str) -> set[str]:
    """The installed distributions that provide top-level ``module``."""
    return {requirement_name(d) for d in installed_distributions().get(module, [])}


def test_what_the_env_and_the_lab_import_is_in_the_base_install():
    # core and lab (the env, rollouts, metrics, the benchmark) import only the base install,
    # inside functions too; batch only at module level (Ray is imported where --ray asks for it)
    base = {requirement_name(r) for r in PYPROJECT["project"]["dependencies"]}
    walked = [
        *((p, True) for room in ("core", "lab") for p in sorted((REPO / "cpg_env" / room).rglob("*.py"))),
        *((p, False) for p in sorted((REPO / "cpg_env" / "batch").rglob("*.py"))),
        (REPO / "cpg_env" / "__init__.py", True),
    ]
    outside = {
        f"{path.relative_to(REPO)}: {module}"
        for path, in_functions in walked
        for module in third_party_imports(path, in_functions=in_functions)
        if not distributions_of(module) & base
    }
    assert not outside, f"imports that the base install does not bring: {sorted(outside)}"


def required_calls() -> list[tuple[str, str, str]]:
    """(file, module, extra) of every ``require``/``require_installed`` call in the packages."""
    calls = []
    for package in ("cpg_env", "agents"):
        for path in sorted((REPO / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if not (
                    isinstance(node, ast.Call)
                    and getattr(node.func, "id", None) in ("require", "require_installed")
                ):
                    continue
                extra = next(k.value.value for k in node.keywords if k.arg == "extra")
                for arg in node.args:
                    calls.append((str(path.relative_to(REPO)), arg.value, extra))
    return calls


def test_every_require_names_an_extra_that_brings_the_module():
    calls = required_calls()
    assert {module.split(".")[0] for _, module, _ in calls} >= {
        "matplotlib",
        "rerun",
        "tyro",
        "torch",
        "imageio",
    }
    wrong = [
        f"{file}: {module} is not in the {extra} extra ({sorted(extra_requirements(extra))})"
        for file, module, extra in calls
        if not distributions_of(module.split(".")[0]) & extra_requirements(extra)
    ]
    assert not wrong, wrong
