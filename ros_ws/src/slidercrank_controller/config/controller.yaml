# Controller parameters (ROS 2 --params-file format), declared by the node from
# slidercrank_controller.params.ControllerParams (the control core) and
# slidercrank_controller.node_config.ControllerNodeParams (the node). SI units.
/**:
  ros__parameters:
    mode: closed_loop            # 'closed_loop' (the law sets the pulses) or 'open_loop' (fixed)
    law: resonance               # 'resonance' (default, converges) or 'paper' (section 2.2 as printed)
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
