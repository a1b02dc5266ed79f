# Low-rate status of the act-and-wait controller.

# stamp: when the status was published, on the controller's clock [s, ns].
std_msgs/Header header

uint8 MODE_OPEN_LOOP = 0    # fixed pulse heights
uint8 MODE_CLOSED_LOOP = 1  # position loop + rod-load loop (paper Fig. 5)
# Control mode [-].
uint8 mode

# Closed-loop law in use (e.g. "paper", "gradient"); empty in open loop [-].
string law

uint8 PHASE_WAIT = 0             # no actuation (coasting)
uint8 PHASE_LAUNCH_POSITIVE = 1  # positive pulse, BDC side turning point -> mid-stroke
uint8 PHASE_LAUNCH_NEGATIVE = 2  # negative pulse, TDC side turning point -> mid-stroke
# Force profile phase at the last sample [-].
uint8 phase

# True when the crank rotates continuously [-].
bool rotating
# +1 counter-clockwise, -1 clockwise, 0 not rotating [-].
int8 direction

# Current pulse heights [N].
float64 pulse_height_positive
float64 pulse_height_negative

# Last position errors at the BDC-side and TDC-side turning points [m].
float64 position_error_bdc
float64 position_error_tdc

# Last rod load magnitudes at the BDC-side and TDC-side turning points [N].
float64 rod_load_bdc
float64 rod_load_tdc

# Frequency of the last complete cycle [Hz]; 0 when unknown.
float64 frequency

# Last force commanded [N].
float64 force

# Sample bookkeeping [-]: received, dropped (NaN, duplicate or out-of-order stamps, unpaired),
# commands published, turning points detected.
uint64 samples_received
uint64 samples_dropped
uint64 commands_sent
uint64 turning_points
# Realtime, newest pair answered (docs/contract.md §6): paired samples the core stepped through but
# that got no command of their own because a newer sample of the same wake-up was answered [-].
# Always 0 in lockstep (one sample at a time) and when driven by an executor.
uint64 samples_skipped

# True when no sample has arrived within the controller's staleness window (it then commands nothing) [-].
bool samples_stale

# Publishers of the plant's sensor topics in this namespace (the larger count of joint_states and
# rod_load) [-]. More than one: a second plant (or replay) mixes its samples in; the controller
# then commands nothing until one publisher is left.
uint32 sensor_publishers
# Why the controller is not commanding although samples arrive (e.g. two plants); empty when none [-].
string warning
