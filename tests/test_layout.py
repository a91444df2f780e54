"""The package layout's import rule, walked with ``ast`` over every module.

Rooms and the direction of their imports (an arrow is "may import"):

    cpg_env.batch        a leaf: the task map and the tables, nothing else of the project
    cpg_env.core         the env and its parts (and the package's face, cpg_env/__init__.py): core only
    cpg_env.lab          core, batch
    cpg_env.tuning       core, lab, batch
    cpg_env.viz          core, lab, batch
    cpg_env.commands     core, lab, batch, tuning, viz (the commands of ``cpgquad``; nothing imports them)
    agents               cpg_env, agents (agents.analysis only from agents.analysis)

Nothing imports ``scripts/`` or ``tests/``, ``cpg_env`` never imports ``agents`` (but through the
shims listed below, which keep saved work loading), and no modules import each other in a circle.
"""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("cpg_env", "agents")
ALLOWED: dict[str, set[str]] = {
    "cpg_env.batch": {"cpg_env.batch"},
    "cpg_env.core": {"cpg_env.core"},
    "cpg_env.lab": {"cpg_env.core", "cpg_env.lab", "cpg_env.batch"},
    "cpg_env.tuning": {"cpg_env.core", "cpg_env.lab", "cpg_env.batch", "cpg_env.tuning"},
    "cpg_env.viz": {"cpg_env.core", "cpg_env.lab", "cpg_env.batch", "cpg_env.viz"},
    "cpg_env.commands": {
        "cpg_env.core", "cpg_env.lab", "cpg_env.batch", "cpg_env.tuning", "cpg_env.viz", "cpg_env.commands",
    },
    "agents": {"cpg_env.core", "cpg_env.lab", "cpg_env.batch", "cpg_env.tuning", "cpg_env.viz", "agents"},
    "agents.analysis": {
        "cpg_env.core", "cpg_env.lab", "cpg_env.batch", "cpg_env.tuning", "cpg_env.viz", "agents",
        "agents.analysis",
    },
}  # fmt: skip
SHIMS: dict[str, str] = {
    "cpg_env.env": "the env's old module (EnvSpec JSON and pickles name cpg_env.env:CPGQuadEnv)",
    "cpg_env.zoo": "the rl-zoo3 recipes' old package (--conf-file cpg_env.zoo in saved commands)",
    "cpg_env.zoo.policy": "ResidualMlpPolicy's old module (rl-zoo3 models saved with it name it)",
    "cpg_env.zoo.__main__": "python -m cpg_env.zoo, the old name of python -m agents.zoo",
}
"""Old module names kept so that saved work loads; each is the new module under its old name."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for package in PACKAGES for p in sorted((REPO / package).rglob("*.py"))}


def room(module: str) -> str:
    """The room a module belongs to: its subpackage, with the package's face in core."""
    parts = module.split(".")
    if parts[0] == "agents":
        return "agents.analysis" if parts[1:2] == ["analysis"] else "agents"
    if parts[1:2] and f"cpg_env.{parts[1]}" in ALLOWED:
        return f"cpg_env.{parts[1]}"
    return "cpg_env.core"  # cpg_env/__init__.py, the CLI and the shims sit at the top


def imported(path: Path) -> set[str]:
    """The project modules a file imports (a ``from package import module`` counts as the module),
    at module level or inside functions alike."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in MODULES}
    return {name for name in found if name.split(".")[0] in (*PACKAGES, "scripts", "tests")}


IMPORTS = {module: imported(path) for module, path in MODULES.items()}


def test_the_walk_sees_every_room_and_an_import_it_must_see():
    assert {room(m) for m in MODULES} == set(ALLOWED)
    assert "cpg_env.core.gaits" in IMPORTS["cpg_env.core.cpg"]
    assert "cpg_env.core.env" in IMPORTS["cpg_env.lab.transitions"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_import_runs_the_way_the_layout_allows(module):
    if module in SHIMS:
        return
    wrong = []
    for name in sorted(IMPORTS[module]):
        if name.split(".")[0] in ("scripts", "tests"):
            wrong.append(f"{name} (nothing imports scripts/ or tests/)")
        elif name in SHIMS:
            wrong.append(f"{name} (a shim for saved work; import the new module)")
        elif name.split(".")[0] in PACKAGES and room(name) not in ALLOWED[room(module)]:
            wrong.append(f"{name} ({room(module)} may not import {room(name)})")
    assert not wrong, f"{module} imports {wrong}"


def test_no_modules_import_each_other_in_a_circle():
    graph = {m: {n for n in names if n in MODULES and n != m} for m, names in IMPORTS.items()}
    # a package's face (__init__) imports its own modules by design; the circle rule is for modules
    faces = {m for m, p in MODULES.items() if p.name == "__init__.py"}
    graph = {m: targets - faces for m, targets in graph.items() if m not in faces}
    circles, state = [], dict.fromkeys(graph, 0)  # 0 new, 1 on the path, 2 done

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                circles.append([*path[path.index(target) :], target])
            elif state.get(target) == 0:
                visit(target, [*path, target])
        state[node] = 2

    for node in sorted(graph):
        if state[node] == 0:
            visit(node, [node])
    assert not circles, f"import circles: {[' -> '.join(c) for c in circles]}"


def test_no_module_is_over_500_lines_and_the_env_under_400():
    sizes = {
        str(path.relative_to(REPO)): len(path.read_text().splitlines())
        for root in (*PACKAGES, "scripts")
        for path in sorted((REPO / root).rglob("*.py"))
    }
    assert len(sizes) > 100  # the walk saw the packages
    assert {path: n for path, n in sizes.items() if n > 500} == {}
    assert sizes["cpg_env/core/env.py"] < 400


def test_a_spec_saved_with_the_old_entry_point_loads():
    import gymnasium as gym

    import cpg_env
    from cpg_env.core.env import CPGQuadEnv

    spec = gym.spec(cpg_env.ENV_ID)
    saved = spec.to_json().replace(cpg_env.ENTRY_POINT, "cpg_env.env:CPGQuadEnv")
    assert '"entry_point": "cpg_env.env:CPGQuadEnv"' in saved
    env = gym.make(gym.envs.registration.EnvSpec.from_json(saved))
    assert isinstance(env.unwrapped, CPGQuadEnv)
    obs, _ = env.reset(seed=0)
    fresh, _ = gym.make(cpg_env.ENV_ID).reset(seed=0)
    assert obs.tobytes() == fresh.tobytes()
    import cpg_env.env as old

    assert old.CPGQuadEnv is CPGQuadEnv and old.RESET_OPTIONS is not None  # the whole module


def test_an_rl_zoo_policy_saved_under_its_old_path_loads(tmp_path):
    pytest.importorskip("stable_baselines3")
    import pickle

    from agents.policy import ResidualMlpPolicy

    # a model.zip names its policy class by module path; one saved before the move says cpg_env.zoo.policy
    old = pickle.dumps(ResidualMlpPolicy, protocol=0).replace(b"agents.policy", b"cpg_env.zoo.policy")
    assert b"cpg_env.zoo.policy" in old
    assert pickle.loads(old) is ResidualMlpPolicy
    import cpg_env.zoo

    assert cpg_env.zoo.load_hyperparams()["CPGQuad-v0"]["policy"] == "agents.policy.ResidualMlpPolicy"
