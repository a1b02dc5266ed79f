# Controller parameters (ROS 2 --params-file format), declared by the node from
# slidercrank_controller.control_params.ControllerParams (the control core) and
# slidercrank_controller.node_config.ControllerNodeParams (the node). SI units.
# Nested sub-tables, as ros2_controllers' files: each mapping is one dataclass (the law's own
# configuration), and its keys are the parameters '<sub-table>.<name>' (e.g. -p resonance.k_load:=0.003).
/**:
  ros__parameters:
    mode: closed_loop            # 'closed_loop' (the law sets the pulses) or 'open_loop' (fixed)
    law: resonance               # 'resonance' (default, converges), 'paper' (section 2.2 as printed)
                                 # or 'extremum' (resonance + extremum seeking, docs/beyond-the-paper.md)
                                 # or 'seek' (decaying-dither search of the lowest cycle peak, then
                                 # held; use with exact_switch_off: true, docs/controller.md)
    startup: law                 # 'law' (loop 1 of the law, the paper) or 'energy' (issue 8: < 8 N)
    pulse_positive: 0.5          # launch from the BDC side [N]: fixed (open loop) / initial (closed)
    pulse_negative: -0.5         # launch from the TDC side [N]: fixed (open loop) / initial (closed)
    exact_switch_off: false      # once rotating, end launches at x_mid between samples (law 'seek': true)
    late_work_compensation: true # with exact_switch_off: late answers' work given back at the next launch
    pulse_min: 0.0               # lower limit of each pulse magnitude, closed loop [N]
    pulse_max: 5.0               # upper limit of each pulse magnitude, closed loop [N]
    resonance:                   # law 'resonance' (laws.ResonanceConfig, docs/controller.md)
      k_position: 2.0            # loop 1: pulse increase per metre of shortfall [N/m]
      position_margin: 0.001     # loop 1: added to the shortfall until rotation [m]
      k_load: 0.002              # loop 2: pulse change per newton of signed dead-centre load [-]
      reference_load: 0.0        # loop 2: signed axial load reference [N]
      max_step: 0.05             # largest pulse change at one turning point [N]
    paper:                       # law 'paper' (laws.PaperConfig)
      k_position: 3.0            # loop 1: pulse increase per metre of shortfall [N/m]
      k_load: 1.0e-4             # loop 2: pulse decrease per newton above the reference [-]
      reference_load: 1.0        # loop 2: reference rod load magnitude [N]
    extremum:                    # law 'extremum' (extremum.ExtremumConfig; inner loop: resonance.*)
      cost: cycle_peak           # measured load it minimises: 'cycle_peak' or 'turning_points'
      initial_reference: 0.0     # initial signed dead-centre load reference [N]
      dither: 1.0                # largest square-wave dither on the reference [N]
      dither_min: 0.25           # smallest dither, once straddling the optimum [N]
      half_period: 12            # cycles per half period of the dither
      settle: 5                  # cycles after each switch left out of the average
      gain: 1.5                  # reference change per unit cost gradient, per period [N]
      max_step: 0.75             # largest reference change per period [N]
      reference_min: -8.0        # [N]
      reference_max: 8.0         # [N]
    seek:                        # law 'seek' (seek.SeekConfig; inner loop: resonance.*)
      initial_reference: -0.5    # initial signed dead-centre load reference [N]
      turning_point_weight: 0.6  # cost = cycle peak + this x the cycle's larger turning-point load
      differential_gain: 0.005   # per cycle F+ up, |F-| down by this x (s_TDC - s_BDC) [-]
      dither: 0.5                # first square-wave dither amplitude on the reference [N]
      decay: 0.5                 # dither amplitude factor per period (+ - - +)
      dither_off: 0.1            # below this the dither stops and the reference is held [N]
      settled_load: 1.0          # search starts once mean |s - s_ref| is below this [N]
      half_period: 6             # cycles per quarter of the dither period
      settle: 3                  # cycles after each switch left out of the average
      gain: 1.5                  # reference change per unit cost gradient, per period [N]
      max_step: 0.5              # largest reference change per period at the first amplitude [N]
      reference_min: -5.0        # [N]
      reference_max: 5.0         # [N]
    energy:                      # start-up 'energy' (startup.EnergyConfig, docs/beyond-the-paper.md)
      force: 3.0                 # launch height during start-up [N] (the start-up's peak force)
      arrival_load: 0.0          # signed dead-centre load aimed for on arrival [N] (0: resonance)
      pass_margin: 0.005         # energy a passing stroke must have to spare [J]
      pump_margin: 0.005         # pump strokes aim this far above the lowest passable energy [J]
      actuator_lead: 0.0         # actuator lag + delay anticipated at a switch-off [s] (initial)
      estimate_lead: true        # measure the lead from the launches
      max_lead: 0.010            # longer or varying lead: leave the start-up to the law [s]
      start_delay: 0.0           # command nothing this long after the first sample [s]
      handover: 8                # settling strokes on the law's profile before the law takes over
    turning_points:              # (raise the hysteresis with the rig's sensor noise)
      velocity_hysteresis: 0.0   # [m/s]
      position_hysteresis: 0.0   # [m]
      min_interval: 0.02         # [s]
    rotation:
      angle_hysteresis: 0.01     # [rad]
      timeout: 1.0               # [s]
    model:                       # the controller's model of the mechanism: the plant's table
      r: 0.0221                  # crank radius [m] (Table 1; the dead centres at x_p = -r, +r)
      l: 0.127                   # connecting rod length [m]
      k: 760.0                   # [N/m]
      c: 1.0                     # [N s/m]
      m_r: 0.017                 # [kg]
      m_l: 0.099                 # [kg]
      m_p: 0.72                  # [kg]
      I_r: 2.94e-6               # [kg m^2]
      I_l: 533.0e-6              # [kg m^2]
      g: 9.81                    # [m/s^2]
      inertia_convention: paper  # as the plant's inertia_convention
    # --- the node (slidercrank_controller.node_config.ControllerNodeParams)
    status_rate_hz: 10.0         # controller_status rate [Hz]
    sample_timeout: 0.5          # wall time without samples before the plant counts as lost [s]
    max_unpaired: 1000           # sensor messages kept while waiting for their pair
    thread_priority: 50          # SCHED_FIFO priority of the hot loop (0 = normal; README)
    lock_memory: true            # mlockall, as ros2_control's lock_memory (docs/realtime.md)
    cpu_affinity: -1             # CPU of the hot loop (-1 = any), as ros2_control's cpu_affinity
    idle_gc: true                # Python's cyclic GC in the hot loop's slack, not at allocations
