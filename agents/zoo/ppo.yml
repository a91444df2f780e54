# RL Baselines3 Zoo hyperparameters for residual PPO on CPGQuad-v0.
#
# Mirrors the project's own defaults (agents/configs/ppo_residual.yaml, agents/config.py PPOConfig):
# 32 envs x 64 steps (the zoo steps them in its own vec env, not the project's native one; the same
# numbers either way), VecNormalize on observations and rewards (gamma 0.99), tanh [64, 64]
# policy and value nets, log_std_init -1.6 (std 0.2), gait-keeping reward weight 0.5, 300k steps.
# ResidualMlpPolicy is SB3's MlpPolicy with a zeroed action head, so that the step-0 mean action
# is exactly the zero residual: the hand-tuned gait (the project's zero_init_action_mean).
#
#   python -m agents.zoo train --algo ppo --env CPGQuad-v0 --conf-file agents.zoo
#   python -m rl_zoo3.train --algo ppo --env CPGQuad-v0 --gym-packages cpg_env \
#       --conf-file "$(python -c 'import agents.zoo as z; print(z.HYPERPARAMS_FILE)')"
CPGQuad-v0:
  n_envs: 32
  n_timesteps: !!float 3e5
  policy: 'agents.policy.ResidualMlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  n_steps: 64
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(log_std_init=-1.6, ortho_init=True, activation_fn=nn.Tanh, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  env_kwargs:
    gait: trot
    reward_weights:
      gait: 0.5
