"""Training grids without a cluster: the --set syntax, the trials it crosses, their configs and run
folders, and the script's error without Ray. (Trials on Ray: test_ray_cluster.py.)"""

import sys

import pytest

from agents.config import DEFAULT_CONFIG, ConfigError
from agents.grid import GridSpec, GridTrial, grid_trials, nested, parse_sets, trial_config, trial_run_dir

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
