# CPG output -> hip angle mapping: hip_i = offset_i + scale_i * y_i (the seed's "scaling/H,
# offset/H"), set front and hind. Angles in radians; a positive angle swings the foot forward.
#
# `shared` is the one set used for every gait without its own entry (and for gait schedules);
# `gaits` holds per-gait sets with their tuned frequency_hz. Written by scripts/tune_mapping.py:
# each entry's `figures` are the open-loop gait's validation on seeds the search never saw
# (speed = distance / time survived, mean ± std over seeds; phase error = the benchmark's mean
# |touchdown-phase error| of LH, RH, RF in cycles; accepted = >= 4 of 5 seeds run 20 s at
# >= 0.3 m/s without falling, and for trot/pace/bound the phase error is <= 0.1 cycle).
# Each entry's figures.command names the run that produced it: with --keep-better, a later run
# replaces an entry only if its search scored higher under the same objective (search seeds only).
shared:
  front: {offset_rad: 0.019, scale_rad: 0.5115}
  hind: {offset_rad: 0.5931, scale_rad: 0.2958}
  frequency_hz: 1.8488
  figures:
    search:
      method: hybrid
      seed: 9
      restarts: 2
      evaluations: 240
      search_seeds: [0, 1]
      episode_s: 10.0
      objective: 0.1313
      start_objective: -0.5201
    validation:
      validation_seeds: [1000, 1001, 1002, 1003, 1004]
      episode_s: 20.0
      walk_lateral: {speed_m_s_mean: 0.439, speed_m_s_std: 0.002, fell: 0/5, passing_seeds: 5/5, phase_error_cycles: 0.023,
        accepted: true}
      walk_diagonal: {speed_m_s_mean: 0.129, speed_m_s_std: 0.115, fell: 0/5, passing_seeds: 0/5, phase_error_cycles: 0.24,
        accepted: false}
      trot: {speed_m_s_mean: 0.505, speed_m_s_std: 0.009, fell: 0/5, passing_seeds: 5/5, phase_error_cycles: 0.154,
        accepted: false}
      pace: {speed_m_s_mean: 0.304, speed_m_s_std: 0.019, fell: 0/5, passing_seeds: 3/5, phase_error_cycles: 0.092,
        accepted: false}
      bound: {speed_m_s_mean: 0.338, speed_m_s_std: 0.022, fell: 0/5, passing_seeds: 5/5, phase_error_cycles: 0.159,
        accepted: false}
      pronk: {speed_m_s_mean: -0.019, speed_m_s_std: 0.001, fell: 0/5, passing_seeds: 0/5, phase_error_cycles: 0.137,
        accepted: false}
      transverse_gallop: {speed_m_s_mean: -0.038, speed_m_s_std: 0.011, fell: 0/5, passing_seeds: 0/5, phase_error_cycles: 0.096,
        accepted: false}
      rotary_gallop: {speed_m_s_mean: 0.109, speed_m_s_std: 0.032, fell: 0/5, passing_seeds: 0/5, phase_error_cycles: 0.234,
        accepted: false}
      canter: {speed_m_s_mean: 0.07, speed_m_s_std: 0.027, fell: 0/5, passing_seeds: 0/5, phase_error_cycles: 0.121,
        accepted: false}
    command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --restarts 2 --shared --seeds
      3 --episode-s 10 --budget 400 --shared-budget 240 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml
      --out results/tuning
gaits:
  walk_lateral:
    front: {offset_rad: 0.4195, scale_rad: 0.8358}
    hind: {offset_rad: 0.4178, scale_rad: 0.5728}
    frequency_hz: 1.2735
    figures:
      search:
        method: hybrid
        seed: 0
        evaluations: 250
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.727
        start_objective: -0.8909
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.835
        speed_m_s_std: 0.019
        speeds_m_s: [0.805, 0.856, 0.843, 0.848, 0.822]
        fell: 0/5
        passing_seeds: 5/5
        phase_error_cycles: 0.117
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 1.531
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --shared --seeds 3 --episode-s
        10 --budget 250 --shared-budget 200 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml --out
        results/tuning
  walk_diagonal:
    front: {offset_rad: -0.0608, scale_rad: 0.5682}
    hind: {offset_rad: 0.2141, scale_rad: 0.6639}
    frequency_hz: 1.3613
    figures:
      search:
        method: hybrid
        seed: 1
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.351
        start_objective: -0.286
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.471
        speed_m_s_std: 0.005
        speeds_m_s: [0.462, 0.469, 0.473, 0.474, 0.475]
        fell: 0/5
        passing_seeds: 5/5
        phase_error_cycles: 0.15
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 2.239
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --restarts 2 --shared --seeds
        3 --episode-s 10 --budget 400 --shared-budget 240 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml
        --out results/tuning
  trot:
    front: {offset_rad: 0.3424, scale_rad: 0.7003}
    hind: {offset_rad: 0.5584, scale_rad: 0.3729}
    frequency_hz: 1.7956
    figures:
      search:
        method: hybrid
        seed: 2
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.4573
        start_objective: -0.2043
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.457
        speed_m_s_std: 0.013
        speeds_m_s: [0.45, 0.458, 0.441, 0.48, 0.455]
        fell: 0/5
        passing_seeds: 5/5
        phase_error_cycles: 0.078
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 2.897
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --restarts 2 --shared --seeds
        3 --episode-s 10 --budget 400 --shared-budget 240 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml
        --out results/tuning
  pace:
    front: {offset_rad: -0.1305, scale_rad: 0.4513}
    hind: {offset_rad: 0.5608, scale_rad: 0.4644}
    frequency_hz: 1.4919
    figures:
      search:
        method: hybrid
        seed: 3
        evaluations: 250
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.6161
        start_objective: -0.4856
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.568
        speed_m_s_std: 0.06
        speeds_m_s: [0.631, 0.609, 0.558, 0.459, 0.585]
        fell: 1/5
        passing_seeds: 4/5
        phase_error_cycles: 0.075
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 1.506
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --shared --seeds 3 --episode-s
        10 --budget 250 --shared-budget 200 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml --out
        results/tuning
  bound:
    front: {offset_rad: -0.0281, scale_rad: 0.2057}
    hind: {offset_rad: 0.0758, scale_rad: 0.7696}
    frequency_hz: 1.4757
    figures:
      search:
        method: hybrid
        seed: 4
        evaluations: 250
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.6244
        start_objective: -0.6429
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.657
        speed_m_s_std: 0.022
        speeds_m_s: [0.619, 0.664, 0.651, 0.668, 0.684]
        fell: 0/5
        passing_seeds: 5/5
        phase_error_cycles: 0.08
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 2.212
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --shared --seeds 3 --episode-s
        10 --budget 250 --shared-budget 200 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml --out
        results/tuning
  pronk:
    front: {offset_rad: -0.4792, scale_rad: 0.2757}
    hind: {offset_rad: 0.4294, scale_rad: 0.5182}
    frequency_hz: 1.5152
    figures:
      search:
        method: hybrid
        seed: 5
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.4956
        start_objective: -0.3032
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.5
        speed_m_s_std: 0.007
        speeds_m_s: [0.505, 0.507, 0.498, 0.488, 0.502]
        fell: 0/5
        passing_seeds: 5/5
        phase_error_cycles: 0.053
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 1.735
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --restarts 2 --shared --seeds
        3 --episode-s 10 --budget 400 --shared-budget 240 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml
        --out results/tuning
  transverse_gallop:
    front: {offset_rad: -0.2009, scale_rad: 0.3433}
    hind: {offset_rad: 0.2629, scale_rad: 0.4972}
    frequency_hz: 1.6099
    figures:
      search:
        method: hybrid
        seed: 6
        evaluations: 250
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.3442
        start_objective: -0.5739
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.369
        speed_m_s_std: 0.001
        speeds_m_s: [0.369, 0.369, 0.372, 0.368, 0.37]
        fell: 0/5
        passing_seeds: 5/5
        phase_error_cycles: 0.071
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 2.839
        accepted: true
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --shared --seeds 3 --episode-s
        10 --budget 250 --shared-budget 200 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml --out
        results/tuning
  rotary_gallop:
    front: {offset_rad: -0.1347, scale_rad: 0.4081}
    hind: {offset_rad: -0.5435, scale_rad: 0.5394}
    frequency_hz: 2.131
    figures:
      search:
        method: hybrid
        seed: 7
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.2292
        start_objective: -0.3613
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.241
        speed_m_s_std: 0.003
        speeds_m_s: [0.239, 0.239, 0.245, 0.239, 0.244]
        fell: 0/5
        passing_seeds: 0/5
        phase_error_cycles: 0.125
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 6.109
        accepted: false
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --restarts 2 --shared --seeds
        3 --episode-s 10 --budget 400 --shared-budget 240 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml
        --out results/tuning
  canter:
    front: {offset_rad: 0.1592, scale_rad: 0.8601}
    hind: {offset_rad: 0.4896, scale_rad: 0.2058}
    frequency_hz: 1.9425
    figures:
      search:
        method: hybrid
        seed: 8
        restarts: 2
        evaluations: 400
        search_seeds: [0, 1, 2]
        episode_s: 10.0
        objective: 0.6163
        start_objective: -0.803
      validation:
        validation_seeds: [1000, 1001, 1002, 1003, 1004]
        episode_s: 20.0
        speed_m_s_mean: 0.397
        speed_m_s_std: 0.208
        speeds_m_s: [0.276, 0.6, 0.558, 0.505, 0.048]
        fell: 0/5
        passing_seeds: 3/5
        phase_error_cycles: 0.061
        legs_without_touchdown: [0, 0, 0, 0, 0]
        cost_of_transport_median: 3.653
        accepted: false
      command: python scripts/tune_mapping.py --tune-frequency --scale-bounds 0.2 1.0 --restarts 2 --shared --seeds
        3 --episode-s 10 --budget 400 --shared-budget 240 --shared-seeds 2 --workers 2 --write results/tuning/mapping.yaml
        --out results/tuning
