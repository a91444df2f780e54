# Resolved CPGQuad residual-PPO config (agents/config.py); every field is spelled out.
env:
  gait: pronk
  frequency_hz: 2.6843
  g: 5.0
  r0: 1.0
  zero_lag: exact
  mapping:
    front_offset_rad: -0.4817
    front_scale_rad: 0.5257
    hind_offset_rad: -0.3843
    hind_scale_rad: 0.3927
    hind_delay_cycles: 0.3373
    left_right_offset_rad: 0.0
    left_right_scale_frac: 0.0
    diagonal_offset_rad: 0.0
    diagonal_scale_frac: 0.0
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
  pushes:
    kicks: []
    interval_s:
    - 2.0
    - 4.0
    size_m_s:
    - 0.0
    - 2.0
    first_s: null
  body:
    mass_scale:
    - 0.7
    - 1.3
    com_offset_m:
    - - -0.02
      - 0.02
    - - -0.02
      - 0.02
    - - -0.02
      - 0.02
    friction_scale:
    - 0.4
    - 1.5
    knee_stiffness_scale:
    - 0.8
    - 1.2
    knee_damping_scale:
    - 0.8
    - 1.2
    hip_gain_scale:
    - 0.8
    - 1.2
    latency_s:
    - 0.0
    - 0.02
    observation_noise: null
  terrain:
    kind: flat
    slope_deg: 0.0
    roughness_m: 0.02
    cell_m: 0.1
    step_height_m: 0.03
    step_length_m: 0.4
  env_id: CPGQuad-v0
  multi_gait: []
  n_envs: 32
  vec_env: native
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  terrain_curriculum: true
ppo:
  learning_rate: 0.0003
  anneal_lr: false
  n_steps: 64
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
  - 64
  - 64
  activation: tanh
  ortho_init: true
  zero_init_action_mean: true
  device: cpu
train:
  exp_name: ppo_robust_c
  total_timesteps: 1000000
  seed: 0
  checkpoint_every_steps: 100000
  log_every_steps: 20000
  run_root: /work/runs2
  progress_bar: false
  tensorboard: true
  stats_window_episodes: 20
  torch_threads: 1
  variant: robust
  init_from: pretrained
eval:
  every_steps: 100000
  seeds:
  - 200
  - 201
  - 202
