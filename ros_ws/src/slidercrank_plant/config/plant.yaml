# Plant parameters (ROS 2 --params-file format). Physics: the paper's Table 1 in SI units,
# declared read-only by the node from slidercrank_model.physical_params.PlantParams (one table, one place).
/**:
  ros__parameters:
    r: 0.0221        # crank radius [m] (22.1 mm)
    l: 0.127         # connecting rod length [m] (127 mm)
    k: 760.0         # spring stiffness [N/m]
    c: 1.0           # damping coefficient C [N s/m]
    m_r: 0.017       # crank mass [kg]
    m_l: 0.099       # connecting rod mass [kg]
    m_p: 0.72        # piston mass [kg]
    I_r: 2.94e-6     # crank polar inertia about the pivot [kg m^2] (2.94 kg mm^2)
    I_l: 533.0e-6    # rod polar inertia as printed [kg m^2] (533 kg mm^2 = m_l l^2/3)
    g: 9.81          # gravity in the mechanism plane, along -y [m/s^2]
    l_0: 0.050       # natural spring length at half stroke [m] (enters no equation)
    inertia_convention: paper   # 'paper' (Eq. 2 as printed) or 'consistent' (centroidal I_l)
    # --- the node: hardware behaviour and clocks (slidercrank_plant.plant_config.PlantNodeParams)
    clock_mode: realtime          # 'realtime' (wall clock, 1 ms deadlines) or 'lockstep' (/clock)
    rate_hz: 1000.0               # sample rate [Hz]
    status_rate_hz: 10.0          # plant_status and /diagnostics rate [Hz]
    force_limit: 5.0              # actuator force limit [N]; commands beyond are clamped
    command_timeout: 0.1          # watchdog [s]: no fresh command -> 0 N and a latched fault
    lockstep_wait_timeout: 2.0    # lockstep: wall time to wait for each answer [s]
    wait_for_subscribers: 1       # subscribers per sensor topic before sample 0 (+ a commander in lockstep)
    wait_for_clock_subscribers: 0 # lockstep: /clock subscribers before sample 0
    autostart: true               # configure + activate on start-up
    start_from_rest: true         # start at the resting angle + rest_offset ...
    rest_offset: 0.05             # ... [rad]
    theta0: 1.5                   # otherwise at theta0 [rad]
    theta_dot0: 0.0               # initial crank speed [rad/s]
    max_speed: 500.0              # physical range of the crank speed [rad/s]
    thread_priority: 50           # SCHED_FIFO priority of the sample thread (0 = normal; README)
    cpu_affinity: -1              # CPU of the sample thread (-1 = any)
    lock_memory: true             # mlockall in realtime (refused: a warning naming the memlock limit)
    # --- imperfection model (slidercrank_model.imperfection.ImperfectionParams); all 0 = perfect
    seed: 0
    theta_resolution: 0.0         # [rad]
    theta_noise_std: 0.0          # [rad]
    x_p_resolution: 0.0           # [m]
    x_p_noise_std: 0.0            # [m]
    rod_load_noise_std: 0.0       # [N]
    actuator_time_constant: 0.0   # [s]
    actuator_delay_steps: 0       # [samples]
