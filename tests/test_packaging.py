"""The wheel ships what the packages read at run time (no wheel is built here: .ci/wheel_check.sh
builds and installs one). Every data file the packages open must lie inside a package and match
a ``[tool.setuptools.package-data]`` pattern of pyproject.toml, or a wheel install goes without it."""

import glob
import os
import re
from importlib.resources import files
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("cpg_env", "agents")


def package_data() -> dict[str, list[str]]:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]


def shipped(package: str) -> set[Path]:
    """The files of ``package`` its package-data patterns take, globbed as setuptools' build_py
    globs them (relative to the package's folder, ``**`` recursive)."""
    root = Path(str(files(package)))
    matched = set()
    for pattern in package_data().get(package, []):
        for name in glob.glob(os.path.join(root, pattern), recursive=True):
            if Path(name).is_file():
                matched.add(Path(name).resolve())
    return matched


def data_files(folder: Path) -> set[Path]:
    """Every file under ``folder`` that is not Python (nor a cache or an install_pretrained staging copy)."""
    return {
        p.resolve()
        for p in folder.rglob("*")
        if p.is_file()
        and p.suffix not in (".py", ".pyc")
        and not any(part == "__pycache__" or part.startswith(".") for part in p.relative_to(folder).parts)
    }


def test_the_default_gait_table_and_mapping_are_package_data_found_through_importlib_resources():
    from cpg_env.core.gaits import GAITS_FILE, gait_names
    from cpg_env.core.mapping import MAPPING_FILE, load_mapping

    configs = Path(str(files("cpg_env") / "configs"))
    read = (GAITS_FILE, MAPPING_FILE)
    assert read == (configs / "gaits.yaml", configs / "mapping.yaml")
    assert GAITS_FILE.is_file() and MAPPING_FILE.is_file()
    assert {GAITS_FILE.resolve(), MAPPING_FILE.resolve()} <= shipped("cpg_env")
    assert "trot" in gait_names() and load_mapping("trot").mapping is not None


def test_the_default_training_config_is_agents_package_data():
    # python -m agents.train (cpgquad-train) from a wheel: its default --config ships in the package
    from agents.config import DEFAULT_CONFIG, resolve_config

    assert Path(str(files("agents") / "configs" / "ppo_residual.yaml")) == DEFAULT_CONFIG
    assert DEFAULT_CONFIG.resolve() in shipped("agents")
    assert not (REPO / "configs" / "ppo_residual.yaml").exists(), "one copy: agents/configs/ppo_residual.yaml"
    assert resolve_config(DEFAULT_CONFIG, gait="trot").env.gait == "trot"


def test_the_console_scripts_are_the_modules_mains():
    import importlib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    scripts = project["scripts"]
    assert scripts == {
        "cpgquad": "cpg_env.cli:main",
        "cpgquad-train": "agents.train:main",
        "cpgquad-video": "cpg_env.viz.video:main",
    }
    # the old console scripts run what cpgquad's subcommands of the same job run
    commands = project["entry-points"]["cpgquad.commands"]
    assert (commands["train"], commands["video"]) == (scripts["cpgquad-train"], scripts["cpgquad-video"])
    for target in scripts.values():
        module, name = target.split(":")
        assert callable(getattr(importlib.import_module(module), name))


def test_package_data_patterns_cover_every_file_the_packages_read():
    from agents.pretrained import PRETRAINED_DIR, list_pretrained
    from cpg_env.core.gaits import CONFIG_DIR
    from cpg_env.core.robot import ASSETS_DIR, DEFAULT_XML

    assert (ASSETS_DIR / DEFAULT_XML).is_file() and list_pretrained()
    for package, folders in (("cpg_env", (ASSETS_DIR, CONFIG_DIR)), ("agents", (PRETRAINED_DIR,))):
        package_dir = Path(str(files(package))).resolve()
        for folder in folders:
            assert folder.resolve().is_relative_to(package_dir), (
                f"{folder} lies outside the {package} package"
            )
            assert data_files(folder), f"{folder} holds no files"
        # every data file of the package, not only these folders: any file there is read by something
        missing = sorted(str(p.relative_to(package_dir)) for p in data_files(package_dir) - shipped(package))
        assert not missing, f"pyproject's package-data for {package} leaves out {missing}"


def test_no_package_module_reads_the_top_level_configs_folder():
    # the training config is package data (agents/configs/ppo_residual.yaml); no module of a package
    # may depend on a configs/ folder at the top of the source tree, which a wheel does not install
    top_level = re.compile(r"""parent\.parent\s*/\s*["']configs["']|["']\.\./configs""")
    offenders = [
        str(path.relative_to(REPO))
        for package in PACKAGES
        for path in sorted((REPO / package).rglob("*.py"))
        if top_level.search(path.read_text())
    ]
    assert not offenders, (
        f"{offenders} read the source tree's configs/, which a wheel does not install: read package "
        "data through importlib.resources (cpg_env/configs/ holds the gait tables and mappings)"
    )


def test_a_missing_gait_table_or_mapping_file_is_named(tmp_path):
    from cpg_env.core.gaits import _load_tables
    from cpg_env.core.mapping import load_mapping

    with pytest.raises(
        FileNotFoundError, match=r"gait table .*no_gaits\.yaml not found.*cpg_env/configs/gaits\.yaml"
    ):
        _load_tables(tmp_path / "no_gaits.yaml")
    with pytest.raises(FileNotFoundError, match=r"mapping file .*no_mapping\.yaml not found"):
        load_mapping("trot", tmp_path / "no_mapping.yaml")
