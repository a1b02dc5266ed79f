# Actuator force command for the slider, answering one plant sample.
# Held by the plant (zero-order hold) until the next command; clamped at the plant's force limit.

# stamp: when the command was computed, on the sender's clock (simulated time in lockstep) [s, ns].
# frame_id: unused (the force acts along the slider axis, x, towards TDC).
std_msgs/Header header

# Stamp of the plant sample (JointState/WrenchStamped header.stamp) this command answers [s, ns].
# Sample-to-command latency = header.stamp - sample_stamp; in lockstep the plant waits for it.
builtin_interfaces/Time sample_stamp

# Sequence number of this command from its sender, starting at 0 and rising by 1 per command [-].
uint64 sequence

# Actuator force on the slider along +x (from the crank towards the piston, i.e. towards TDC) [N].
# Must be finite; NaN/inf commands are rejected and counted by the plant.
float64 force
