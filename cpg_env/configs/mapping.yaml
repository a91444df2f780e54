# CPG output -> hip angle mapping: hip_i = offset_i + scale_i * y_i (the seed's "scaling/H,
# offset/H"), set front and hind. Angles in radians; a positive angle swings the foot forward.
# hind.delay_cycles is how much later in its hip cycle a hind foot lands than a front one; the CPG's
# chains are given the gait table's lags less it, so that the footfalls follow the table.
# left_right.offset_rad (only where it is not 0) is added to the left hips' offsets and taken from
# the right ones': the trim that stops a gait whose left and right feet land apart from turning.
# left_right.scale_frac multiplies the left hips' scales by (1 + it) and the right ones' by (1 - it);
# diagonal.offset_rad and diagonal.scale_frac do the same for LF and RH against LH and RF. With them
# every leg has its own offset and scale (cpg_env.core.mapping.HipMapping).
#
# `shared` is the one set used for every gait without its own entry (a gait switch brings its own);
# `gaits` holds per-gait sets with their tuned frequency_hz. Written by scripts/tune_mapping.py:
# each entry's `figures` are the open-loop gait's validation on seeds the search never saw
# (speed = distance / time survived, mean ± std over seeds; entrained_seeds = seeds on which every
# leg lands once per CPG cycle, phase-locked, at the table's lag (cpg_env.lab.metrics.footfall_fidelity),
# without a fall and, in the walks, with every duty >= 0.5; per-leg lists are LF LH RH RF means over
# seeds; accepted = >= 4 of 5 seeds entrained; fast_seeds = seeds at >= 0.3 m/s for the whole episode;
# heading_change_turns = how far each seed's torso turned, in turns, + to the left).
# Each entry's figures.command names the run that produced it: with --keep-better, a later run
# replaces an entry only if its search scored higher under the same objective (search seeds only).
shared:
  front: {offset_rad: 0.7352, scale_rad: 0.06}
  hind: {offset_rad: 0.2097, scale_rad: 0.606, delay_cycles: -0.2384}
  frequency_hz: 1.0785
  figures:
    search:
      method: hybrid
      seed: 9
      restarts: 2
      evaluations: 240
      search_seeds: [0]
      episode_s: 20.0
      objective_kind: speed subject to entrainment
      objective: -8.4351
      start_objective: -17.9933
    validation:
      validation_seeds: [1000, 1001, 1002, 1003, 1004]
      episode_s: 20.0
      walk_lateral: {speed_m_s_mean: -0.221, speed_m_s_std: 0.001, fell: 0/5, entrained_seeds: 0/5, fast_seeds: 0/5,
        accepted: false}
      walk_diagonal: {speed_m_s_mean: -0.134, speed_m_s_std: 0.001, fell: 0/5, entrained_seeds: 4/5, fast_seeds: 0/5,
        accepted: true}
      trot: {speed_m_s_mean: -0.118, speed_m_s_std: 0.002, fell: 0/5, entrained_seeds: 0/5, fast_seeds: 0/5, accepted: false}
      pace: {speed_m_s_mean: -0.198, speed_m_s_std: 0.007, fell: 0/5, entrained_seeds: 0/5, fast_seeds: 0/5, accepted: false}
      bound: {speed_m_s_mean: 0.13, speed_m_s_std: 0.003, fell: 0/5, entrained_seeds: 0/5, fast_seeds: 0/5, accepted: false}
      pronk: {speed_m_s_mean: 0.126, speed_m_s_std: 0.001, fell: 0/5, entrained_seeds: 4/5, fast_seeds: 0/5, accepted: true}
      transverse_gallop: {speed_m_s_mean: 0.013, speed_m_s_std: 0.002, fell: 0/5, entrained_seeds: 0/5, fast_seeds: 0/5,
        accepted: false}
      rotary_gallop: {speed_m_s_mean: -0.029, speed_m_s_std: 0.001, fell: 0/5, entrained_seeds: 0/5, fast_seeds: 0/5,
        accepted: false}
      canter: {speed_m_s_mean: -0.16, speed_m_s_std: 0.001, fell: 0/5, entrained_seeds: 0/5, fast_seeds: 0/5, accepted: false}
    command: python scripts/tune_mapping.py --tune-frequency --frequency-hz 1.5 --frequency-bounds 0.8 3.0 --seeds
      3 --episode-s 20 --budget 500 --restarts 2 --shared --shared-budget 240 --shared-seeds 1 --workers 2 --write
      configs/mapping.yaml --out results/tuning
gaits:
  walk_lateral:
    front: {offset_rad: -0.094, scale_rad: 0.5642}
    hind: {offset_rad: 0.3027, scale_rad: 0.1185, delay_cycles: -0.0282}
    frequency_hz: 1.1689
    figures:
      search:
        method: hybrid
        seed: 0
        restarts: 2
        evaluations: 500
        search_seeds: [0, 1, 2]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        objective: 0.4259
        start_objective: -14.8866
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.426
        speed_m_s_std: 0.0
        speeds_m_s: [0.426, 0.426, 0.426, 0.426, 0.426]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 5/5
        touchdowns_per_cycle: [0.998, 0.998, 0.998, 0.998]
        locking: [0.999, 0.999, 0.999, 0.999]
        duty: [0.531, 0.675, 0.667, 0.532]
        lag_error_cycles: [0.0, -0.053, -0.053, 0.001]
        cost_of_transport_median: 1.068
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --frequency-hz 1.5 --frequency-bounds 0.8 3.0 --seeds
        3 --episode-s 20 --budget 500 --restarts 2 --shared --shared-budget 240 --shared-seeds 1 --workers 2 --write
        configs/mapping.yaml --out results/tuning
  walk_diagonal:
    front: {offset_rad: -0.2554, scale_rad: 0.311}
    hind: {offset_rad: -0.239, scale_rad: 0.4699, delay_cycles: -0.2219}
    frequency_hz: 2.0637
    figures:
      search:
        method: hybrid
        seed: 1
        restarts: 2
        evaluations: 500
        search_seeds: [0, 1, 2]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        objective: 0.0822
        start_objective: -14.9284
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.082
        speed_m_s_std: 0.002
        speeds_m_s: [0.08, 0.08, 0.083, 0.083, 0.084]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 0/5
        touchdowns_per_cycle: [0.996, 0.996, 0.996, 0.996]
        locking: [0.997, 0.997, 0.997, 0.997]
        duty: [0.703, 0.564, 0.57, 0.706]
        lag_error_cycles: [0.0, -0.03, -0.031, -0.0]
        cost_of_transport_median: 10.238
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --frequency-hz 1.5 --frequency-bounds 0.8 3.0 --seeds
        3 --episode-s 20 --budget 500 --restarts 2 --shared --shared-budget 240 --shared-seeds 1 --workers 2 --write
        configs/mapping.yaml --out results/tuning
  trot:
    front: {offset_rad: 0.3449, scale_rad: 0.8583}
    hind: {offset_rad: 0.5025, scale_rad: 0.2894, delay_cycles: -0.2427}
    frequency_hz: 1.8231
    figures:
      search:
        method: hybrid
        seed: 0
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        objective: 0.8039
        start_objective: -19.1456
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.807
        speed_m_s_std: 0.01
        speeds_m_s: [0.789, 0.812, 0.811, 0.815, 0.808]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 5/5
        touchdowns_per_cycle: [0.975, 1.006, 0.975, 1.006]
        locking: [0.998, 0.998, 0.997, 0.998]
        duty: [0.255, 0.561, 0.552, 0.254]
        lag_error_cycles: [0.0, -0.03, -0.025, 0.003]
        cost_of_transport_median: 1.798
        accepted: true
      command: python scripts/tune_mapping.py --gaits trot --seed -2 --tune-frequency --frequency-hz 1.5 --frequency-bounds
        0.8 3.0 --seeds 3 --episode-s 20 --budget 400 --restarts 2 --workers 2 --keep-better --write configs/mapping.yaml
        --out results/tuning_trot_seed0
  pace:
    front: {offset_rad: 0.0887, scale_rad: 0.4128}
    hind: {offset_rad: 0.7443, scale_rad: 0.2406, delay_cycles: -0.0604}
    frequency_hz: 2.072
    figures:
      search:
        method: hybrid
        seed: 103
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        objective: 0.5819
        start_objective: -10.6181
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.579
        speed_m_s_std: 0.011
        speeds_m_s: [0.559, 0.589, 0.581, 0.578, 0.59]
        fell: 0/5
        entrained_seeds: 4/5
        fast_seeds: 5/5
        touchdowns_per_cycle: [0.992, 1.019, 0.992, 0.992]
        locking: [0.997, 0.997, 0.997, 0.997]
        duty: [0.283, 0.513, 0.492, 0.284]
        lag_error_cycles: [0.0, -0.098, -0.082, -0.0]
        cost_of_transport_median: 1.257
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --frequency-hz 1.5 --frequency-bounds 0.8 3.0 --seeds
        3 --episode-s 20 --budget 400 --restarts 2 --seed 100 --workers 2 --keep-better --write configs/mapping.yaml
        --out results/tuning_seed100
  bound:
    front: {offset_rad: 0.0588, scale_rad: 0.8392}
    hind: {offset_rad: -0.5325, scale_rad: 0.4309, delay_cycles: -0.3803}
    frequency_hz: 2.8323
    figures:
      search:
        method: hybrid
        seed: 704
        restarts: 1
        evaluations: 200
        search_seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        generator: cpg
        objective: 0.6642
        start_objective: 0.6495
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.661
        speed_m_s_std: 0.004
        speeds_m_s: [0.662, 0.658, 0.66, 0.658, 0.668]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 5/5
        touchdowns_per_cycle: [1.0, 0.957, 0.957, 1.0]
        locking: [0.988, 0.972, 0.973, 0.988]
        duty: [0.297, 0.269, 0.271, 0.294]
        lag_error_cycles: [0.0, -0.04, -0.039, 0.0]
        cost_of_transport_median: 5.731
        accepted: true
      command: python scripts/tune_mapping.py --gaits bound --seeds 10 --episode-s 20 --budget 200 --restarts 1
        --tune-frequency --frequency-hz 2.8666 --frequency-bounds 0.8 3.0 --start 0.0327 0.7557 -0.6406 0.3533 -0.3812
        --workers 2 --seed 700 --validation-seeds 5 --out results/tuning_bound10 --write cpg_env/configs/mapping.yaml
  pronk:
    front: {offset_rad: -0.4817, scale_rad: 0.5257}
    hind: {offset_rad: -0.3843, scale_rad: 0.3927, delay_cycles: 0.3373}
    frequency_hz: 2.6843
    figures:
      search:
        method: hybrid
        seed: 5
        restarts: 2
        evaluations: 500
        search_seeds: [0, 1, 2]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        objective: 0.3496
        start_objective: -16.3748
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.349
        speed_m_s_std: 0.002
        speeds_m_s: [0.352, 0.351, 0.351, 0.345, 0.349]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 5/5
        touchdowns_per_cycle: [1.014, 1.014, 1.014, 1.014]
        locking: [0.976, 0.992, 0.993, 0.974]
        duty: [0.503, 0.465, 0.463, 0.502]
        lag_error_cycles: [0.0, 0.001, 0.007, 0.004]
        cost_of_transport_median: 4.587
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --frequency-hz 1.5 --frequency-bounds 0.8 3.0 --seeds
        3 --episode-s 20 --budget 500 --restarts 2 --shared --shared-budget 240 --shared-seeds 1 --workers 2 --write
        configs/mapping.yaml --out results/tuning
  transverse_gallop:
    front: {offset_rad: 0.0141, scale_rad: 0.6747}
    hind: {offset_rad: -0.6595, scale_rad: 0.4301, delay_cycles: -0.42}
    left_right: {offset_rad: 0.0376, scale_frac: -0.3071}
    diagonal: {offset_rad: -0.0742, scale_frac: 0.0492}
    frequency_hz: 2.9776
    figures:
      search:
        method: cmaes
        seed: 968
        restarts: 1
        evaluations: 291
        search_seeds: [0, 1, 2]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        generator: cpg
        objective: 0.6431
        start_objective: -10.0055
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.644
        speed_m_s_std: 0.002
        speeds_m_s: [0.644, 0.647, 0.643, 0.644, 0.641]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 5/5
        heading_change_turns: [0.02, 0.02, 0.02, 0.02, 0.02]
        touchdowns_per_cycle: [1.008, 1.008, 0.963, 0.989]
        locking: [0.988, 0.984, 0.977, 0.99]
        duty: [0.301, 0.297, 0.283, 0.315]
        lag_error_cycles: [0.0, -0.004, -0.049, -0.045]
        cost_of_transport_median: 4.727
        accepted: true
      command: python scripts/tune_mapping.py --gaits transverse_gallop --seeds 3 --episode-s 20 --budget 300 --restarts
        1 --tune-frequency --frequency-hz 2.8323 --frequency-bounds 1.0 3.0 --start 0.0588 0.8392 -0.5325 0.4309
        -0.3803 --tune-per-leg --method cmaes --sigma0 0.08 --workers 2 --seed 962 --write cpg_env/configs/mapping.yaml
        --out results/tuning_transverse
  rotary_gallop:
    front: {offset_rad: 0.1083, scale_rad: 0.7047}
    hind: {offset_rad: -0.1898, scale_rad: 0.4044, delay_cycles: -0.36}
    frequency_hz: 2.9261
    figures:
      search:
        method: hybrid
        seed: 107
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        objective: 0.002
        start_objective: -13.4705
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.002
        speed_m_s_std: 0.007
        speeds_m_s: [-0.002, 0.003, 0.016, 0.0, -0.005]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 0/5
        touchdowns_per_cycle: [0.968, 0.987, 1.002, 1.006]
        locking: [0.976, 0.984, 0.984, 0.979]
        duty: [0.27, 0.288, 0.283, 0.348]
        lag_error_cycles: [0.0, -0.052, -0.088, -0.018]
        cost_of_transport_median: 14646.909
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --frequency-hz 1.5 --frequency-bounds 0.8 3.0 --seeds
        3 --episode-s 20 --budget 400 --restarts 2 --seed 100 --workers 2 --keep-better --write configs/mapping.yaml
        --out results/tuning_seed100
  canter:
    front: {offset_rad: 0.3543, scale_rad: 0.8283}
    hind: {offset_rad: 0.3515, scale_rad: 0.0741, delay_cycles: -0.0801}
    left_right: {offset_rad: 0.0237, scale_frac: -0.0083}
    diagonal: {offset_rad: 0.037, scale_frac: 0.1392}
    frequency_hz: 1.8805
    figures:
      search:
        method: cmaes
        seed: 950
        restarts: 1
        evaluations: 231
        search_seeds: [0, 1, 2, 3, 4, 5, 6, 7]
        episode_s: 20.0
        objective_kind: speed subject to entrainment
        generator: cpg
        objective: 0.4468
        start_objective: -2.1648
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.448
        speed_m_s_std: 0.002
        speeds_m_s: [0.45, 0.447, 0.449, 0.445, 0.446]
        fell: 0/5
        entrained_seeds: 5/5
        fast_seeds: 5/5
        heading_change_turns: [0.07, 0.08, 0.07, 0.06, 0.07]
        touchdowns_per_cycle: [1.004, 1.004, 0.969, 0.993]
        locking: [0.998, 0.953, 0.976, 0.966]
        duty: [0.301, 0.308, 0.663, 0.481]
        lag_error_cycles: [0.0, 0.041, 0.085, -0.046]
        cost_of_transport_median: 3.352
        accepted: true
      command: python scripts/tune_mapping.py --gaits canter --seeds 8 --episode-s 20 --budget 240 --restarts 1
        --tune-frequency --frequency-hz 1.9459 --frequency-bounds 1.0 2.8 --tune-per-leg --left-right-rad -0.0002
        --per-leg-trims -0.1099 0.0553 0.1299 --start 0.3369 0.9178 0.3659 0.0265 -0.077 --method cmaes --sigma0
        0.04 --workers 2 --seed 942 --write cpg_env/configs/mapping.yaml --out results/tuning_canter
