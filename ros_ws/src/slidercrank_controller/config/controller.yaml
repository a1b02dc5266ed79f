# Controller parameters (ROS 2 --params-file format), declared by the node from
# slidercrank_controller.params.ControllerParams (the control core) and
# slidercrank_controller.node_config.ControllerNodeParams (the node). SI units.
/**:
  ros__parameters:
    mode: closed_loop            # 'closed_loop' (the law sets the pulses) or 'open_loop' (fixed)
    law: resonance               # 'resonance' (default, converges), 'paper' (section 2.2 as printed)
                                 # or 'extremum' (resonance + extremum seeking, docs/beyond-the-paper.md)
    startup: law                 # 'law' (loop 1 of the law, the paper) or 'energy' (issue 8: < 8 N)
    pulse_positive: 0.5          # launch from the BDC side [N]: fixed (open loop) / initial (closed)
    pulse_negative: -0.5         # launch from the TDC side [N]: fixed (open loop) / initial (closed)
    pulse_min: 0.0               # lower limit of each pulse magnitude, closed loop [N]
    pulse_max: 5.0               # upper limit of each pulse magnitude, closed loop [N]
    # --- law 'resonance' (docs/controller.md)
    resonance_k_position: 2.0    # loop 1: pulse increase per metre of shortfall [N/m]
    resonance_position_margin: 0.001  # loop 1: added to the shortfall until rotation [m]
    resonance_k_load: 0.002      # loop 2: pulse change per newton of signed dead-centre load [-]
    resonance_reference_load: 0.0     # loop 2: signed axial load reference [N]
    resonance_max_step: 0.05     # largest pulse change at one turning point [N]
    # --- law 'paper'
    paper_k_position: 3.0        # loop 1: pulse increase per metre of shortfall [N/m]
    paper_k_load: 1.0e-4         # loop 2: pulse decrease per newton above the reference [-]
    paper_reference_load: 1.0    # loop 2: reference rod load magnitude [N]
    # --- law 'extremum': the 'resonance' law with its reference found online (docs/beyond-the-paper.md)
    extremum_cost: cycle_peak    # measured load it minimises: 'cycle_peak' or 'turning_points'
    extremum_initial_reference: 0.0   # initial signed dead-centre load reference [N]
    extremum_dither: 1.0         # largest square-wave dither on the reference [N]
    extremum_dither_min: 0.25    # smallest dither, once straddling the optimum [N]
    extremum_half_period: 12     # cycles per half period of the dither
    extremum_settle: 5           # cycles after each switch left out of the average
    extremum_gain: 1.5           # reference change per unit cost gradient, per period [N]
    extremum_max_step: 0.75      # largest reference change per period [N]
    extremum_reference_min: -8.0 # [N]
    extremum_reference_max: 8.0  # [N]
    # --- start-up 'energy': energy shaping against the separatrix (docs/beyond-the-paper.md)
    energy_force: 3.0            # launch height during start-up [N] (the start-up's peak force)
    energy_arrival_load: 0.0     # signed dead-centre load aimed for on arrival [N] (0: resonance)
    energy_pass_margin: 0.005    # energy a passing stroke must have to spare [J]
    energy_pump_margin: 0.005    # pump strokes aim this far above the lowest passable energy [J]
    energy_actuator_lead: 0.0    # actuator lag + delay anticipated at a switch-off [s] (initial)
    energy_estimate_lead: true   # measure the lead from the launches
    energy_max_lead: 0.010       # longer or varying lead: leave the start-up to the law [s]
    energy_start_delay: 0.0      # command nothing this long after the first sample [s]
    energy_handover: 8           # settling strokes on the law's profile before the law takes over
    # --- the controller's model of the mechanism (start-up 'energy' only; Table 1, as the plant)
    model_k: 760.0               # [N/m]
    model_c: 1.0                 # [N s/m]
    model_m_r: 0.017             # [kg]
    model_m_l: 0.099             # [kg]
    model_m_p: 0.72              # [kg]
    model_I_r: 2.94e-6           # [kg m^2]
    model_I_l: 533.0e-6          # [kg m^2]
    model_g: 9.81                # [m/s^2]
    model_inertia_convention: paper   # as the plant's inertia_convention
    # --- turning points and rotation (raise the hysteresis with the rig's sensor noise)
    tp_velocity_hysteresis: 0.0  # [m/s]
    tp_position_hysteresis: 0.0  # [m]
    tp_min_interval: 0.02        # [s]
    rotation_angle_hysteresis: 0.01   # [rad]
    rotation_timeout: 1.0        # [s]
    # --- geometry (Table 1)
    r: 0.0221                    # crank radius [m]
    l: 0.127                     # connecting rod length [m]
    # --- the node (slidercrank_controller.node_config.ControllerNodeParams)
    status_rate_hz: 10.0         # controller_status rate [Hz]
    sample_timeout: 0.5          # wall time without samples before the plant counts as lost [s]
    max_unpaired: 1000           # sensor messages kept while waiting for their pair
    thread_priority: 50          # SCHED_FIFO priority of the hot loop (0 = normal; README)
