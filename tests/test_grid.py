"""Training grids without a cluster: the --set syntax, the trials it crosses, their configs and run
folders, the trials' default CPUs and summary status, and the script's errors without Ray.
(Trials on Ray: test_ray_cluster.py.)"""

import re
import sys

import pytest

from agents.config import DEFAULT_CONFIG, ConfigError
from agents.grid import (
    GridSpec,
    GridTrial,
    default_cpus_per_trial,
    grid_markdown,
    grid_trials,
    nested,
    parse_sets,
    trial_config,
    trial_row,
    trial_run_dir,
    trial_status,
)

CONFIG = str(DEFAULT_CONFIG)


def test_set_values_are_read_as_yaml_and_split_outside_brackets():
    sets = parse_sets(["ppo.learning_rate=1e-4,3e-4", "ppo.net_arch=[64,64],[128, 128]", "env.n_envs=2"])
    assert sets == {
        "ppo.learning_rate": [1e-4, 3e-4],
        "ppo.net_arch": [[64, 64], [128, 128]],
        "env.n_envs": [2],
    }
    for bad in ("learning_rate=1e-4", "ppo.learning_rate", "ppo.learning_rate="):
        with pytest.raises(ConfigError, match=r"SECTION\.KEY"):
            parse_sets([bad])


def test_the_grid_crosses_gaits_seeds_and_values_gaits_outermost():
    trials = grid_trials(["trot", "pace"], [0, 1], {"ppo.learning_rate": [1e-4, 3e-4]})
    assert [(t.gait, t.seed, t.overrides["ppo.learning_rate"]) for t in trials] == [
        (g, s, lr) for g in ("trot", "pace") for s in (0, 1) for lr in (1e-4, 3e-4)
    ]
    assert len({t.name for t in trials}) == 8
    assert GridTrial("trot", 0).tag == "default"
    assert nested({"ppo.learning_rate": 1, "train.seed": 2}) == {
        "ppo": {"learning_rate": 1},
        "train": {"seed": 2},
    }


def test_a_trial_config_and_run_folder(tmp_path):
    spec = GridSpec("g", str(tmp_path), CONFIG, overrides={"train": {"total_timesteps": 1000}})
    trial = GridTrial("pace", 3, {"ppo.learning_rate": 1e-4})
    config = trial_config(spec, trial)
    assert (config.env.gait, config.train.seed, config.ppo.learning_rate) == ("pace", 3, 1e-4)
    assert config.train.total_timesteps == 1000
    run_dir = trial_run_dir(spec, trial)
    assert run_dir.parent == tmp_path / "g" and run_dir.name.endswith("_pace__3__g-learning_rate=0.0001")
    with pytest.raises(ConfigError):
        trial_config(spec, GridTrial("trot", 0, {"ppo.no_such_key": 1}))


def test_train_grid_without_ray_says_how_to_install_it(load_script, monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)
    assert load_script("train_grid").main(["--run-root", str(tmp_path)]) == 2
    assert 'pip install "cpgquad[ray]"' in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "ppo.no_such_key=1"], r"unknown key 'no_such_key'"),
        (["--cpus-per-trial", "0"], r"cpus_per_trial must be > 0, got 0\.0"),
        (["--max-failures", "-1"], r"max_failures must be >= 0, got -1"),
        (["--schedule-timeout-s", "0"], r"schedule_timeout_s must be > 0, got 0\.0"),
        (["--total-timesteps", "0"], r"total_timesteps"),
    ],
)
def test_train_grid_checks_its_arguments_before_it_looks_for_ray(
    load_script, monkeypatch, tmp_path, capsys, argv, message
):
    monkeypatch.setitem(sys.modules, "ray", None)
    assert load_script("train_grid").main(["--run-root", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert "pip install" not in err
    assert not any(tmp_path.iterdir())  # nothing written for a grid that cannot run


def test_a_trial_holds_its_envs_cpus_or_what_the_largest_node_has(tmp_path):
    spec = GridSpec("g", str(tmp_path), CONFIG, overrides={"env": {"n_envs": 4}})
    configs = [trial_config(spec, GridTrial("trot", 0))]
    assert default_cpus_per_trial(configs, [{"CPU": 2.0, "memory": 1e9}]) == 2.0  # a 2-core machine
    assert default_cpus_per_trial(configs, [{"CPU": 1.0}, {"CPU": 8.0}]) == 4.0
    assert default_cpus_per_trial(configs, [{"CPU": 0.0}]) == 4.0  # no CPUs anywhere: the error says so


def test_a_trial_that_trained_no_step_is_never_called_done(tmp_path):
    spec = GridSpec("g", str(tmp_path), CONFIG)
    trial = GridTrial("trot", 0)
    run_dir = trial_run_dir(spec, trial)
    run_dir.mkdir(parents=True)  # a trial that never started, or ended before its first checkpoint
    row = trial_row(trial, run_dir)
    assert row["timesteps"] == 0
    assert trial_status(row, None) == "not trained"
    assert trial_status(row, RuntimeError("worker died")) == "error"
    assert trial_status(row | {"timesteps": 64}, None) == "done"
    row |= {"status": trial_status(row, None), "error": ""}
    assert "| not trained | 0 |" in grid_markdown([row])


def test_set_values_are_read_as_the_project_yaml_reads_them():
    from agents.grid import parse_sets

    sets = parse_sets(["ppo.learning_rate=1e-4,3e-4", "ppo.net_arch=[64,64],[128,128]", "env.gait=trot"])
    assert sets == {
        "ppo.learning_rate": [1e-4, 3e-4],
        "ppo.net_arch": [[64, 64], [128, 128]],
        "env.gait": ["trot"],
    }
    assert isinstance(parse_sets(["ppo.learning_rate=1.5e4"])["ppo.learning_rate"][0], float)
    with pytest.raises(ValueError, match=r"--set value '\[1,' is not valid YAML"):
        parse_sets(["ppo.net_arch=[1,"])
