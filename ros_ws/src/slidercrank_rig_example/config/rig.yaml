# The example rig driver (slidercrank-rig-driver): the kit's table
# (slidercrank_driver.contract_params.DriverParams) and the driver's own (RigParams), side by side.
/**:
  ros__parameters:
    # --- the kit: contract behaviour and clocks
    clock_mode: realtime          # must match the device's clock_mode (checked at configure)
    rate_hz: 1000.0               # must match the device's rate_hz [Hz]
    status_rate_hz: 10.0          # plant_status and /diagnostics [Hz]
    force_limit: 5.0              # [N] commands beyond are clamped (the drive clamps at its own)
    command_timeout: 0.1          # watchdog [s]: no fresh command -> 0 N, latched fault
    lockstep_wait_timeout: 2.0    # lockstep only [s]
    wait_for_subscribers: 1
    autostart: true
    max_speed: 500.0              # [rad/s]
    thread_priority: 50           # SCHED_FIFO of the driver's loop thread (0 = normal)
    # --- the driver's own (slidercrank_rig_example.driver.RigParams)
    device_host: 127.0.0.1
    device_port: 47402
    io_timeout: 0.1               # [s] no answer or sample of the drive -> latched device fault
