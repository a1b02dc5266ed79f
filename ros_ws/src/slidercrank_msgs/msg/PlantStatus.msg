# Low-rate status of the plant (emulator or rig driver): lifecycle, faults, timing, command counters.

# stamp: when the status was published, on the plant's clock [s, ns].
std_msgs/Header header

# Lifecycle state id, as lifecycle_msgs/State (1 unconfigured, 2 inactive, 3 active, 4 finalized) [-].
uint8 lifecycle_state

# Clock of the plant: "realtime" (wall clock, 1 kHz deadlines) or "lockstep" (simulated time on /clock) [-].
string clock_mode

uint8 FAULT_NONE = 0
uint8 FAULT_COMMAND_TIMEOUT = 1   # no fresh command within command_timeout while active
uint8 FAULT_STATE_OUT_OF_RANGE = 2  # the mechanism left its physical range (speed limit exceeded)
uint8 FAULT_NON_FINITE_STATE = 3    # the integrator produced a non-finite state
uint8 FAULT_DEVICE = 4              # the device failed: a call raised, a bad reading, a device fault
uint8 FAULT_SECOND_COMMANDER = 5    # commands of two live commanders interleave
# Latched fault (FAULT_NONE when clear); actuation stays at 0 N until the clear_fault service [-].
uint8 fault
# Human-readable description of the latched fault; empty when clear [-].
string fault_message

# Force applied to the slider over the last step [N], the last valid command, and the force limit [N].
float64 applied_force
float64 commanded_force
float64 force_limit

# Sample rate achieved over the last status window [Hz] and the nominal rate [Hz].
float64 achieved_rate
float64 nominal_rate

# Period jitter over the last status window: |actual period - nominal period|, p50, p99, max [s].
float64 period_jitter_p50
float64 period_jitter_p99
float64 period_jitter_max

# Sample-to-command latency over the last status window: wall time from publishing a sample to
# receiving the command that answers it (ActuatorCommand.sample_stamp), p50, p99, max [s].
float64 command_latency_p50
float64 command_latency_p99
float64 command_latency_max

# Totals since start [-]: samples published, deadlines missed (realtime), commands received, rejected
# (non-finite), clamped (beyond the force limit), command timeouts (watchdog trips).
uint64 samples_published
uint64 deadline_misses
uint64 commands_received
uint64 commands_rejected
uint64 commands_clamped
uint64 command_timeouts

# Stalls since start [-]: realtime loop passes more than 5 ms after the previous one (the process
# was not run, or a device call blocked; that time is not charged to the commander), and device
# steps (write + read) that took longer than one period (either clock).
uint64 stalls
uint64 device_stalls
# Publishers of actuator_command matched now, and whether commands of two of them interleave
# (a second live commander: fault FAULT_SECOND_COMMANDER) [-].
uint32 command_publishers
