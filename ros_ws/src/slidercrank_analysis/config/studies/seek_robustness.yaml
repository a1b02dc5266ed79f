# Issue 27: the law 'seek' (exact switch-off, both start-ups) on mechanisms that differ
# from the controller's model (true k and m_p ±5 %, the controller keeping Table 1) and with the
# "1x" rig noise of rig_imperfections.yaml (1 mrad, 20 um, 0.2 N), from rest, 40 s, steady state
# the last 41 cycles (≈ the last 8 s). The open-loop optimum of each perturbed mechanism is in
# docs/controller.md (scripts/sweep_open_loop.py --optimise --plant k=..., m_p=...).
# Run: nice -n 10 slidercrank-study ros_ws/src/slidercrank_analysis/config/studies/seek_robustness.yaml --figures docs/studies
study: seek_robustness
description: law seek (both start-ups) x true k, m_p (the corners of ±5 %) x rig noise, from rest
seed: 2701
duration: 40.0
cycles: 41
axes:
  - name: strategy
    cases:
      seek: {controller: {law: seek, startup: law, exact_switch_off: true}}
      seek_energy: {controller: {law: seek, startup: energy, exact_switch_off: true}}
  - name: noise
    cases:
      "0": {}
      "1x": {imperfection: {theta_noise_std: 1.0e-3, x_p_noise_std: 20.0e-6, rod_load_noise_std: 0.2}}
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
     mask: startup_success, file: seek-cycle-peak-max.png,
     title: "steady cycle-peak rod load, max of the last 41 cycles [N] (mean over noise 0 / 1x)"}
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: tp_load_max_N, facet: strategy,
     mask: startup_success, file: seek-tp-load-max.png,
     title: "steady rod load at the turning points, max [N] (mean over noise 0 / 1x)"}
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: rotating_at_end, facet: strategy,
     file: seek-rotating.png, title: "rotating at 40 s (fraction over noise 0 / 1x)"}
