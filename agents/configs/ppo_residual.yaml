# Residual PPO on CPGQuad-v0 (agents/config_schema.py documents every field).
#
# Layers, applied in order: `defaults`, then `gaits.<gait>` (the gait being trained) or
# `multi_gait` (a run whose gaits share one policy), then `direct` when env.action_mode is
# "direct", then the command line.
# Unknown keys at any level are errors. A run's resolved config.yaml is a valid --config too.
#
# Budget: 300k env steps, the budget of the shipped per-gait policies (agents/pretrained/; the
# multi-gait one had 2M). Speed on the 2-core dev machine, trot, seed 0, the machine otherwise idle
# (python scripts/bench_vector_env.py --ppo ..., docs/results/speed.md): 4,499 env steps/s end to end
# including the PPO updates (67 s per 300k run), 2.50x the 1,797 of the settings before the native
# vector env (4 envs x 512 steps in a DummyVecEnv, in the same run); +20 % over the hand-tuned CPG
# with the gait kept after 225,280 steps, 50 s (before: 245,760 steps, 135 s). 64 envs x 32 steps
# ran faster (5,036/s) but learned slower (0.99 m/s at 300k against 1.07). The updates cost per
# minibatch (80 a rollout), hardly per sample, and fewer minibatches learned slower (batch 512,
# 10 epochs: not within 300k; batch 512, 5 epochs: not within 400k).

defaults:
  env:                            # the env's own defaults (cpg_env/core/env_config.py) unless set here
    reward_weights:
      gait: 0.5                   # the gait-keeping term; 0.5 from the measured trade-off (README)
    vec_env: native               # all robots in one MuJoCo call (CPGQuadVectorEnv); the same numbers as dummy
    n_envs: 32                    # more robots per policy call and per MuJoCo call: both cost per call
  ppo:
    learning_rate: 3.0e-4
    n_steps: 64                   # x 32 envs = 2048 steps per rollout, as with 4 x 512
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
    torch_threads: 1              # 2 was slower: torch's OpenMP workers spin while MuJoCo's threads step
  # Deterministic episodes during training (agents/config_schema.py, EvalConfig): at step 0 (the
  # hand-tuned gait's figures, before any episode ends) and with each checkpoint. best/ keeps the
  # fastest evaluation in which no episode fell and every episode kept its gait. One evaluation
  # (3 seeds x 20 s of trot, the shipped policy) took 4.6 s on the shared 2-core dev machine.
  eval:
    every_steps: 100000
    seeds: [200, 201, 202]        # not the training envs' (0-31) nor cpgquad evaluate's (100-109)

# Per-gait overrides (same sections as `defaults`). Every gait runs on its own frequency and hip
# mapping from cpg_env/configs/mapping.yaml, which the run pins in its config.yaml.
gaits:
  # walk_lateral: 300k keeps the walk on 9/10 fresh episodes at +15 %; 600k runs +33 % but keeps
  # it on only 4/10 (the left hind foot starts to double-step), so the shipped one is the 300k run.
  rotary_gallop:
    env:
      reward_weights:
        gait: 2.0                 # at 0.5 the policy kept the gait on 3/10 episodes, at 2.0 on 10/10
  # the per-leg canter and transverse gallop (seeds 3000-3009 choose, 4000-4009 judge): at 2.0 the
  # policies kept them on 9/10 and 8/10 choosing but 6/10 and 4/10 judged; at 4.0 on 10/10 and 10/10
  # choosing, 10/10 and 9/10 judged (at 0.5, 0/10 judged)
  canter:
    env:
      reward_weights:
        gait: 4.0
  transverse_gallop:
    env:
      reward_weights:
        gait: 4.0

# One policy for every gait (--multi-gait ...): the gait is drawn at each reset. 16 envs of 128
# steps put many gaits into every 2048-step rollout; 4 envs of 512 steps held only 2-4, and the
# policy trained that way (2M steps) kept pace on 0 of 10 episodes.
# Tried and not kept: [256, 256] with gait weight 1.0 (3M steps) kept no gait and fell in pronk.
multi_gait:
  env:
    n_envs: 16
  ppo:
    n_steps: 128                  # x 16 envs = 2048 steps per rollout, as for one gait
  train:
    total_timesteps: 3000000
  eval:
    every_steps: 500000           # each evaluation runs every gait on each seed: 59 s for 9 gaits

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

# Robust residuals (`--variant robust`, train.variant: robust): the same policy and PPO, trained
# off the perfect world as legged_gym and MuJoCo Playground's Go1 are: random kicks (legged_gym
# pushes up to 1 m/s), a body drawn at every reset within the robustness benchmark's ranges, and
# a curriculum (agents/curriculum.py: each env climbs from flat ground and no kicks to 10 degree
# slopes, 4 cm roughness and 4 cm steps and kicks of up to 2 m/s while it keeps its feet). Installed as
# load_pretrained(gait, variant="robust").
robust:
  env:
    pushes:
      interval_s: [2.0, 4.0]
      size_m_s: [0.0, 2.0]        # past the kick where the open loop falls (0.75-1.5 m/s by gait)
    body:
      mass_scale: [0.7, 1.3]
      com_offset_m: [-0.02, 0.02]
      friction_scale: [0.4, 1.5]
      knee_stiffness_scale: [0.8, 1.2]
      knee_damping_scale: [0.8, 1.2]
      hip_gain_scale: [0.8, 1.2]
      latency_s: [0.0, 0.02]
    terrain:
      kind: flat
    terrain_curriculum: true
  train:
    exp_name: ppo_robust
    init_from: pretrained         # the gait's flat policy: from a fresh one, robust runs learnt to walk slower
    total_timesteps: 1000000
