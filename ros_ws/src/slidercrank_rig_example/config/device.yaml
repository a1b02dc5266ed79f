# The example device (slidercrank-rig-device), ROS parameter-file format so the same table
# machinery reads it (slidercrank_rig_example.device_core.DeviceParams). Physics keys of
# slidercrank_model.physical_params.PlantParams may be added; absent ones are Table 1.
/**:
  ros__parameters:
    host: 127.0.0.1
    port: 47402               # UDP port (0: any free one, printed on start)
    clock_mode: realtime      # realtime: own 1 kHz clock; lockstep: one step per force frame
    rate_hz: 1000.0           # [Hz]
    # The drive's watchdog [s]: no force frame -> FAULT 0x8130, 0 N. A drive would keep ~0.1 s; on
    # this shared 2-core machine (load 20-26) the driver was seen not run for over a second.
    watchdog_timeout: 2.0
    force_limit: 10.0         # the drive's own clamp [N] (the driver clamps at its force_limit first)
    max_speed: 500.0          # [rad/s] beyond it FAULT 0x8611
    rest_offset: 0.05         # start at the resting angle + this [rad]
    thread_priority: 50       # SCHED_FIFO priority of the device loop (0: normal)
