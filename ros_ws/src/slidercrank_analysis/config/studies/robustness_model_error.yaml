# Study (b): robustness of each strategy to model error in k and m_p (±10 %).
# The mechanism's true k and m_p (plant.*) move by the factor; the controller keeps its model of
# Table 1 (model.k, model.m_p), so a factor 1.05 is a model 5 % too soft / too light.
# Run: nice -n 10 slidercrank-study ros_ws/src/slidercrank_analysis/config/studies/robustness_model_error.yaml --figures docs/studies
study: robustness_model_error
description: strategies x true k and m_p against the controller's nominal model, from rest
seed: 1502
duration: 40.0      # mechanism seconds per run: start-up + >= 150 cycles
cycles: 10          # steady = last 10 cycles (the report's default)
axes:
  - name: strategy
    cases:
      paper: {controller: {law: paper, startup: law}}
      default: {controller: {law: resonance, startup: law}}
      startup_energy: {controller: {law: resonance, startup: energy}}
      law_extremum: {controller: {law: extremum, startup: law}}
  - name: k_factor
    param: plant.k
    relative: true
    grid: {start: 0.9, stop: 1.1, num: 9}
  - name: m_p_factor
    param: plant.m_p
    relative: true
    grid: {start: 0.9, stop: 1.1, num: 9}
outputs: [startup_success, time_to_rotation_s, startup_peak_N, overall_peak_N, steady_frequency_Hz,
          tp_load_mean_N, tp_load_max_N, cycle_peak_mean_N, cycle_peak_max_N, peak_force_N,
          energy_startup_J]
plots:
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: startup_success, facet: strategy,
     file: robustness-success.png, title: "start-up success (rotating at 40 s)"}
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: time_to_rotation_s, facet: strategy,
     mask: startup_success, file: robustness-time-to-rotation.png, title: "time to rotation [s]"}
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: startup_peak_N, facet: strategy,
     file: robustness-startup-peak.png, title: "start-up peak rod load [N]"}
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: tp_load_mean_N, facet: strategy,
     mask: startup_success, file: robustness-steady-tp-load.png,
     title: "steady rod load at the turning points [N] (last 10 cycles)"}
  - {kind: heatmap, x: k_factor, y: m_p_factor, value: cycle_peak_mean_N, facet: strategy,
     mask: startup_success, file: robustness-steady-cycle-peak.png,
     title: "steady cycle-peak rod load [N] (last 10 cycles)"}
