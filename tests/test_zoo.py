"""RL Baselines3 Zoo recipes (agents.zoo): the hyperparameters mirror the project's PPO defaults,
the launcher says what to install when rl_zoo3 is missing, and a 2k-step zoo run trains, saves,
loads, acts, replays (enjoy) and records a video. The rl_zoo3 tests skip without the ``zoo`` extra."""

import subprocess
import sys
from shlex import quote, split

import numpy as np
import pytest
import torch

import cpg_env
from agents.config import DEFAULT_CONFIG, resolve_config
from agents.zoo.__main__ import COMMANDS, main, with_defaults
from cpg_env import zoo


def zoo_cli(command_line: str) -> None:
    """``python -m agents.zoo <command_line>``, in this process."""
    main(split(command_line))


def zoo_settings() -> dict:
    return zoo.load_hyperparams()[cpg_env.ENV_ID]


def policy_kwargs(settings: dict) -> dict:
    return eval(settings["policy_kwargs"], {"dict": dict, "nn": torch.nn})  # as rl_zoo3 reads it


def test_zoo_hyperparameters_mirror_the_projects_residual_ppo_defaults():
    config = resolve_config(DEFAULT_CONFIG, gait="trot")
    p, settings = config.ppo, zoo_settings()
    assert zoo.HYPERPARAMS_FILE.is_file() and zoo.HYPERPARAMS_FILE.name == "ppo.yml"
    assert settings["n_envs"] == config.env.n_envs == 32
    assert settings["n_timesteps"] == config.train.total_timesteps
    for key in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef"):
        assert settings[key] == getattr(p, key), key
    assert (settings["vf_coef"], settings["max_grad_norm"]) == (p.vf_coef, p.max_grad_norm)
    assert settings["learning_rate"] == p.learning_rate and not p.anneal_lr
    kwargs = policy_kwargs(settings)
    assert kwargs["log_std_init"] == p.log_std_init
    assert kwargs["net_arch"] == {"pi": list(p.net_arch), "vf": list(p.net_arch)}
    assert kwargs["activation_fn"] is torch.nn.Tanh and p.activation == "tanh"
    assert kwargs["ortho_init"] == p.ortho_init
    normalize = eval(settings["normalize"], {"dict": dict})
    assert normalize == {
        "norm_obs": config.env.norm_obs,
        "norm_reward": config.env.norm_reward,
        "clip_obs": config.env.clip_obs,
    }
    assert settings["env_kwargs"]["reward_weights"]["gait"] == config.env.reward_weights.gait == 0.5
    assert settings["policy"] == "agents.policy.ResidualMlpPolicy" and p.zero_init_action_mean


def test_conf_file_module_gives_a_fresh_copy_each_read():
    # rl_zoo3 deletes keys from the dict it reads; a second run in one process must still find them
    first = zoo.hyperparams
    del first[cpg_env.ENV_ID]["n_timesteps"]
    assert "n_timesteps" in zoo.hyperparams[cpg_env.ENV_ID]


def test_residual_policy_starts_at_the_zero_residual():
    from stable_baselines3 import PPO

    from agents.policy import ResidualMlpPolicy

    env = cpg_env.make()
    kwargs = policy_kwargs(zoo_settings())
    model = PPO(ResidualMlpPolicy, env, n_steps=64, batch_size=64, policy_kwargs=kwargs)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(action, np.zeros(env.action_space.shape, dtype=action.dtype))
    assert model.policy.log_std.detach().numpy() == pytest.approx(-1.6)
    env.close()


def test_launcher_defaults_and_its_error_without_rl_zoo3(monkeypatch, capsys):
    assert with_defaults("train", ["-n", "10"]) == split("--env CPGQuad-v0 -n 10 --conf-file agents.zoo")
    assert with_defaults("train", ["--env=X", "-conf", "my.yml"]) == ["--env=X", "-conf", "my.yml"]
    assert with_defaults("enjoy", ["--env-kwargs", "gait:'pace'"])[:2] == ["--env", "CPGQuad-v0"]
    with pytest.raises(SystemExit) as usage:
        main(["--help"])
    assert usage.value.code == 0 and "cpgquad[zoo]" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="unknown command 'plot'"):
        main(["plot"])
    for name in ("rl_zoo3", "rl_zoo3.utils", *COMMANDS.values()):
        monkeypatch.setitem(sys.modules, name, None)  # import of rl_zoo3 fails as if not installed
    for command in COMMANDS:
        with pytest.raises(SystemExit, match=r'rl_zoo3 is not installed: pip install "cpgquad\[zoo\]"'):
            main([command, "--algo", "ppo"])


def test_python_m_cpg_env_zoo_runs_as_a_module():
    done = subprocess.run(
        [sys.executable, "-m", "agents.zoo", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "python -m agents.zoo {train,enjoy,record_video}" in done.stdout


def test_rl_zoo3_trains_saves_and_replays_cpgquad(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3", reason="rl_zoo3 is not installed (pip install 'cpgquad[zoo]')")
    pytest.importorskip("requests", reason="rl_zoo3's enjoy imports requests (pip install 'cpgquad[zoo]')")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", list(sys.argv))  # main() sets it for rl_zoo3's argparse
    logs = tmp_path / "logs"
    # one 4 x 512-step rollout and its update, with the shipped hyperparameters otherwise
    zoo_cli(f"train --algo ppo -n 2048 --seed 0 --eval-freq -1 --num-threads 1 -f {quote(str(logs))}")
    run = logs / "ppo" / "CPGQuad-v0_1"
    model_path, stats = run / "CPGQuad-v0.zip", run / "CPGQuad-v0" / "vecnormalize.pkl"
    assert model_path.is_file() and stats.is_file() and (run / "CPGQuad-v0" / "config.yml").is_file()

    model = PPO.load(model_path, device="cpu")
    assert model.num_timesteps == 2048 and type(model.policy).__name__ == "ResidualMlpPolicy"
    venv = VecNormalize.load(str(stats), DummyVecEnv([lambda: cpg_env.make(reward_weights={"gait": 0.5})]))
    venv.training = False
    obs = venv.reset()
    for _ in range(5):
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (1, 8) and np.all(np.isfinite(action))
        obs, _, _, _ = venv.step(action)
    venv.close()

    zoo_cli(f"enjoy --algo ppo --no-render -n 50 --num-threads 1 -f {quote(str(logs))}")
    videos = tmp_path / "videos"
    zoo_cli(f"record_video --algo ppo -n 10 -f {quote(str(logs))} -o {quote(str(videos))}")
    (video,) = videos.glob("*.mp4")
    assert video.stat().st_size > 1000
