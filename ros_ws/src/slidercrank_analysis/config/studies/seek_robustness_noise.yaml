# Issue 27: law 'seek' (exact switch-off, both start-ups) under the "1x" rig noise of
# rig_imperfections.yaml (1 mrad, 20 um, 0.2 N) on the mechanisms of seek_robustness.yaml (true
# k and m_p at the corners of ±5 %, the controller keeping Table 1), three noise seeds per
# corner (each task has its own seed: study seed + task index), so that the law's figure is a
# mean over seeds like the noisy optimum's (docs/controller.md).
# Run: nice -n 10 slidercrank-study ros_ws/src/slidercrank_analysis/config/studies/seek_robustness_noise.yaml --figures docs/studies
study: seek_robustness_noise
description: law seek (both start-ups) x true k, m_p (the corners of ±5 %) x 3 noise seeds, 1x noise, from rest
seed: 2702
duration: 40.0
cycles: 41
axes:
  - name: strategy
    cases:
      seek: {controller: {law: seek, startup: law, exact_switch_off: true},
             imperfection: {theta_noise_std: 1.0e-3, x_p_noise_std: 20.0e-6, rod_load_noise_std: 0.2}}
      seek_energy: {controller: {law: seek, startup: energy, exact_switch_off: true},
                    imperfection: {theta_noise_std: 1.0e-3, x_p_noise_std: 20.0e-6, rod_load_noise_std: 0.2}}
  - name: replicate
    cases:
      a: {}
      b: {}
      c: {}
  - name: k_factor
    param: plant.k
    relative: true
    values: [0.95, 1.05]
  - name: m_p_factor
    param: plant.m_p
    relative: true
    values: [0.95, 1.05]
outputs: [startup_success, rotating_at_end, time_to_rotation_s, startup_peak_N, steady_frequency_Hz,
          tp_load_mean_N, tp_load_max_N, cycle_peak_mean_N, cycle_peak_max_N, rotation_direction]
plots:
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: cycle_peak_max_N, facet: strategy,
     mask: startup_success, file: seek-noise-cycle-peak-max.png,
     title: "1x noise: steady cycle-peak rod load, max of the last 41 cycles [N] (mean over 3 seeds)"}
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: rotating_at_end, facet: strategy,
     file: seek-noise-rotating.png, title: "1x noise: rotating at 40 s (fraction over 3 seeds)"}
