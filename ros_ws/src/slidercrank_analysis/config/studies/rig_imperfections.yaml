# Study (c): rig imperfections (sensor noise, encoder quantisation, actuator lag and delay) vs the
# steady rod load, for the default law and the extremum-seeking law (the energy start-up under lag
# and delay: docs/beyond-the-paper.md).
# Noise "1x" is the rig of scripts/compare_strategies.py --rig (1 mrad, 20 um, 0.2 N); each task
# has its own noise seed (from the study seed and the task index).
# Run: nice -n 10 slidercrank-study ros_ws/src/slidercrank_analysis/config/studies/rig_imperfections.yaml --figures docs/studies
study: rig_imperfections
description: rig imperfection levels x strategies, from rest, steady rod load
seed: 1503
duration: 40.0
cycles: 10
axes:
  - name: strategy
    cases:
      default: {controller: {law: resonance, startup: law}}
      law_extremum: {controller: {law: extremum, startup: law}}
  - name: noise
    cases:
      "0": {}
      "1x": {imperfection: {theta_noise_std: 1.0e-3, x_p_noise_std: 20.0e-6, rod_load_noise_std: 0.2}}
      "4x": {imperfection: {theta_noise_std: 4.0e-3, x_p_noise_std: 80.0e-6, rod_load_noise_std: 0.8}}
  - name: actuator
    cases:
      ideal: {}
      lag_5ms: {imperfection: {actuator_time_constant: 0.005}}
      lag_5ms_delay_2: {imperfection: {actuator_time_constant: 0.005, actuator_delay_steps: 2}}
  - name: quantisation
    cases:
      "off": {}
      12bit_10um: {imperfection: {theta_resolution: 1.5339807878856412e-3, x_p_resolution: 10.0e-6}}
outputs: [startup_success, time_to_rotation_s, startup_peak_N, steady_frequency_Hz,
          tp_load_mean_N, tp_load_max_N, cycle_peak_mean_N, cycle_peak_max_N, peak_force_N]
plots:
  - {kind: heatmap, x: noise, y: actuator, value: tp_load_mean_N, facet: strategy,
     mask: startup_success, file: rig-steady-tp-load.png,
     title: "steady rod load at the turning points [N] (mean over quantisation)"}
  - {kind: heatmap, x: noise, y: actuator, value: cycle_peak_mean_N, facet: strategy,
     mask: startup_success, file: rig-steady-cycle-peak.png,
     title: "steady cycle-peak rod load [N] (mean over quantisation)"}
  - {kind: heatmap, x: noise, y: actuator, value: startup_peak_N, facet: strategy,
     file: rig-startup-peak.png, title: "start-up peak rod load [N] (mean)"}
  - {kind: heatmap, x: noise, y: actuator, value: startup_success, facet: strategy,
     file: rig-success.png, title: "start-up success rate"}
