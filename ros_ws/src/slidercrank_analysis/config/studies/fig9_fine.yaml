# Study (a): the paper's Fig. 9 at fine resolution: open loop, fixed pulse heights F+ (launch from
# the BDC side) and F- (from the TDC side), 0.9 .. 2 N each in 0.1 N steps (step: 0.05 gives 529
# runs, ~10 min on 2 idle cores; 0.1 N = 144 runs fits a shared machine), from rest
# (resting angle + 0.05 rad), 30 s each (scripts/sweep_open_loop.py: 40 s).
# Run: nice -n 10 slidercrank-study ros_ws/src/slidercrank_analysis/config/studies/fig9_fine.yaml --figures docs/studies
study: fig9_fine
description: open-loop pulse heights F+ x F- (Fig. 9), from rest
seed: 1501
duration: 30.0      # rotation from rest within 30 s, steady = last 10 cycles
cycles: 10
base:
  controller: {mode: open_loop}
axes:
  - name: F_pos
    param: controller.pulse_positive
    grid: {start: 0.9, stop: 2.0, step: 0.1}
  - name: F_neg
    param: controller.pulse_negative
    grid: {start: -0.9, stop: -2.0, step: -0.1}
outputs: [startup_success, time_to_rotation_s, startup_peak_N, steady_frequency_Hz,
          tp_load_mean_N, tp_load_max_N, cycle_peak_mean_N, cycle_peak_max_N]
plots:
  - {kind: scatter, x: steady_frequency_Hz, y: tp_load_mean_N, group: F_pos,
     mask: startup_success, file: fig9-tp-load-vs-frequency.png,
     title: "Fig. 9: steady rod load at the turning points vs frequency (colour: F+)"}
  - {kind: scatter, x: steady_frequency_Hz, y: cycle_peak_mean_N, group: F_pos,
     mask: startup_success, file: fig9-cycle-peak-vs-frequency.png,
     title: "steady cycle-peak rod load vs frequency (colour: F+)"}
  - {kind: heatmap, x: F_pos, y: F_neg, value: time_to_rotation_s, mask: startup_success,
     file: fig9-time-to-rotation.png, title: "time to rotation from rest [s] (blank: none in 30 s)"}
  - {kind: heatmap, x: F_pos, y: F_neg, value: tp_load_mean_N, mask: startup_success,
     file: fig9-tp-load.png, title: "steady rod load at the turning points [N]"}
  - {kind: heatmap, x: F_pos, y: F_neg, value: steady_frequency_Hz, mask: startup_success,
     file: fig9-frequency.png, title: "steady frequency [Hz]"}
