# Residual PPO on CPGQuad-v0 (agents/config.py documents every field).
#
# Layers, applied in order: `defaults`, then `gaits.<gait>` (the gait being trained; skipped for
# multi-gait runs), then `direct` when env.action_mode is "direct", then the command line.
# Unknown keys at any level are errors. A run's resolved config.yaml is a valid --config too.
#
# Budget: 300k env steps, the budget of the shipped per-gait policies (agents/pretrained/; the
# multi-gait one had 2M). Measured on the 2-core dev machine, 4 envs in one process (vec_env:
# dummy) including the PPO updates: 2,300-2,400 env steps/s with two runs sharing the cores, so
# about 2.2 min per 300k run.

defaults:
  env:
    gait: trot
    multi_gait: []
    frequency_hz: null            # the gait's tuned frequency from configs/mapping.yaml
    generator: cpg
    action_mode: residual
    max_offset_rad: 0.15
    max_scale_frac: 0.25
    control_dt: 0.02
    time_limit_s: 20.0
    reset_noise_scale: 0.01
    reward_weights:
      gait: 0.5                   # the gait-keeping term; 0.5 from the measured trade-off (README)
    n_envs: 4
    vec_env: dummy                # a 0.3 ms env step is cheaper than a subprocess round trip
    norm_obs: true
    norm_reward: true
  ppo:
    learning_rate: 3.0e-4
    n_steps: 512                  # x 4 envs = 2048 steps per rollout (~2 episodes of 20 s)
    batch_size: 256
    n_epochs: 10
    gamma: 0.99                   # ~100-step (2 s) horizon: a few gait cycles
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    log_std_init: -1.6            # std 0.2: +-0.03 rad offsets, +-5 % amplitude at the start
    net_arch: [64, 64]
    activation: tanh
    zero_init_action_mean: true   # step-0 mean action is exactly the hand-tuned gait
  train:
    exp_name: ppo_residual
    total_timesteps: 300000
    seed: 0
    checkpoint_every_steps: 100000
    log_every_steps: 20000
    run_root: runs

# Per-gait overrides (same sections as `defaults`). None tuned yet: every gait starts from the
# defaults, with its own frequency and hip mapping from configs/mapping.yaml.
gaits:
  trot: {}
  pace: {}
  bound: {}

# PPO from scratch on the four hip targets: no hand-tuned gait to stay near, so it explores
# widely from the start. Same budget as the residual runs, so their learning curves compare.
direct:
  env:
    action_mode: direct
    reward_weights:
      gait: 0.0                   # no CPG cycle to keep footfalls on
  ppo:
    log_std_init: -0.5            # std 0.6 of the +-1 action range
    zero_init_action_mean: false  # SB3's ortho init (gain 0.01) is near zero anyway
  train:
    exp_name: ppo_direct
