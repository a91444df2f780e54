# Resolved CPGQuad residual-PPO config (agents/config.py); every field is spelled out.
env:
  gait: trot
  frequency_hz: null
  g: 5.0
  r0: 1.0
  zero_lag: exact
  mapping: null
  generator: cpg
  cpg_start: settled
  switch_ramp_cycles: 0.0
  action_mode: residual
  max_offset_rad: 0.15
  max_scale_frac: 0.25
  control_dt: 0.02
  reward_weights:
    forward: 2.0
    healthy: 0.5
    energy: 0.002
    action: 0.02
    drift: 0.5
    yaw: 0.5
    tracking_sigma_m_s: 0.25
    gait: 0.5
  target_speed: null
  terminate_when_unhealthy: true
  health_limits:
    min_upright: 0.5
    min_body_height_m: 0.1
  reset_noise_scale: 0.01
  spine_target_rad: 0.0
  time_limit_s: 20.0
  xml_file: ghostdog.xml
  env_id: CPGQuad-v0
  multi_gait:
  - walk_lateral
  - walk_diagonal
  - trot
  - pace
  - bound
  - pronk
  - transverse_gallop
  - rotary_gallop
  - canter
  n_envs: 16
  vec_env: dummy
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
ppo:
  learning_rate: 0.0003
  anneal_lr: false
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: null
  log_std_init: -1.6
  net_arch:
  - 256
  - 256
  activation: tanh
  ortho_init: true
  zero_init_action_mean: true
  device: cpu
train:
  exp_name: distilled
  total_timesteps: 3000000
  seed: 0
  checkpoint_every_steps: 100000
  log_every_steps: 20000
  run_root: runs/distill3
  progress_bar: true
  tensorboard: true
  stats_window_episodes: 20
  torch_threads: 1
