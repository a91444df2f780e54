"""The project's one YAML loader: duplicate keys are errors naming the key and the file, YAML 1.2
floats are floats, and every YAML the project reads goes through it."""

import ast
from pathlib import Path

import pytest

from agents.config import ConfigError, read_yaml, resolve_config
from cpg_env.core.gaits import _load_tables
from cpg_env.core.mapping import load_mapping_table
from cpg_env.core.yaml_loader import YAMLFileError, parse_yaml, read_yaml_file

REPO = Path(__file__).resolve().parents[1]


def test_a_duplicate_key_is_refused_naming_the_key_the_lines_and_the_file(tmp_path):
    path = tmp_path / "twice.yaml"
    path.write_text("a: 1\nb:\n  c: 2\n  c: 3\n")
    with pytest.raises(
        YAMLFileError,
        match=r"(?s)YAML file .*twice\.yaml is not valid YAML.*duplicate key 'c' \(first at line 3\).*line 4",
    ):
        read_yaml_file(path)


def test_a_duplicate_key_in_a_flow_mapping_is_refused_too():
    with pytest.raises(YAMLFileError, match=r"duplicate key 'LH'"):
        parse_yaml("phases: {LF: 0, LH: 0.5, LH: 0.25, RF: 0.5}\n", "inline.yaml")


def test_a_merge_key_may_still_override_what_it_merges():
    text = "base: &base {a: 1, b: 2}\nderived:\n  <<: *base\n  b: 3\n"
    assert parse_yaml(text, "merge.yaml")["derived"] == {"a": 1, "b": 3}


@pytest.mark.parametrize(
    ("text", "value"),
    [("1.5e4", 1.5e4), ("1e-3", 1e-3), ("3e-4", 3e-4), ("-2E5", -2e5), (".5e3", 500.0), ("1.5e+4", 1.5e4)],
)
def test_yaml_1_2_floats_are_read_as_floats(text, value):
    parsed = parse_yaml(f"x: {text}\n", "floats.yaml")["x"]
    assert isinstance(parsed, float) and parsed == value


def test_strings_ints_and_yaml_1_1_floats_read_as_before():
    parsed = parse_yaml("a: 1e\nb: e5\nc: 12\nd: 0.5\ne: .inf\nf: 1.5e4x\ng: trot\n", "kinds.yaml")
    assert parsed == {"a": "1e", "b": "e5", "c": 12, "d": 0.5, "e": float("inf"), "f": "1.5e4x", "g": "trot"}


def test_a_config_reads_1_5e4_as_a_number(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_text("defaults:\n  train:\n    total_timesteps: 20000\n  ppo:\n    learning_rate: 1.5e4\n")
    assert resolve_config(path, "trot").ppo.learning_rate == 1.5e4


def test_a_duplicate_key_in_a_training_config_names_the_key_and_the_file(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_text("defaults:\n  train:\n    seed: 1\n    seed: 2\n")
    with pytest.raises(
        ConfigError, match=r"(?s)config file .*config\.yaml is not valid YAML.*duplicate key 'seed'"
    ):
        read_yaml(path)


def test_a_duplicate_gait_in_a_mapping_file_names_it_and_the_file(tmp_path):
    entry = "{front: {offset_rad: 0.1, scale_rad: 0.5}, hind: {offset_rad: -0.2, scale_rad: 0.8}}"
    path = tmp_path / "mapping.yaml"
    path.write_text(f"shared: {entry}\ngaits:\n  trot: {entry}\n  trot: {entry}\n")
    with pytest.raises(
        ValueError, match=r"(?s)mapping file .*mapping\.yaml is not valid YAML.*duplicate key 'trot'"
    ):
        load_mapping_table(path)


def test_a_duplicate_gait_in_a_gait_table_names_it_and_the_file(tmp_path):
    path = tmp_path / "gaits.yaml"
    phases = "{phases: {LF: 0, LH: 0.5, RH: 0, RF: 0.5}}"
    path.write_text(f"gaits:\n  trot: {phases}\n  trot: {phases}\n")
    with pytest.raises(
        ValueError, match=r"(?s)gait table .*gaits\.yaml is not valid YAML.*duplicate key 'trot'"
    ):
        _load_tables(path)


def test_no_package_module_reads_yaml_but_through_the_loader():
    allowed = {"cpg_env/core/yaml_loader.py"}
    offenders = []
    for package in ("cpg_env", "agents", "scripts"):
        for path in sorted((REPO / package).rglob("*.py")):
            name = str(path.relative_to(REPO))
            for node in ast.walk(ast.parse(path.read_text())):
                if (
                    isinstance(node, ast.Attribute)
                    and isinstance(node.value, ast.Name)
                    and node.value.id == "yaml"
                    and node.attr
                    in ("load", "safe_load", "full_load", "unsafe_load", "load_all", "safe_load_all")
                    and name not in allowed
                ):
                    offenders.append(f"{name}:{node.lineno}")
    assert not offenders, (
        f"{offenders} read YAML without cpg_env.core.yaml_loader (duplicate keys would pass)"
    )
