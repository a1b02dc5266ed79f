# A turning point of the piston: where its velocity changes sign (a dead centre once the crank
# rotates, an oscillation end before), with what the controller decided there.

# stamp: stamp of the plant sample at which the turning point was detected [s, ns].
std_msgs/Header header

uint8 SIDE_BDC = 0  # piston at its negative extreme (towards BDC, x_p -> -r)
uint8 SIDE_TDC = 1  # piston at its positive extreme (towards TDC, x_p -> +r)
# Which side of the stroke this turning point is on [-].
uint8 side

# Running count of turning points since the controller started or was reset [-].
uint32 index

# Time of the turning point (sample time, simulated time in lockstep) [s].
float64 time

# Piston position at the turning point, 0 at half stroke, + towards TDC [m].
float64 piston_position

# Crank angle at the turning point, 0 at TDC, unwrapped [rad].
float64 crank_angle

# Rod load at the turning point: force of the connecting rod on the piston, pin frame [N].
float64 rod_load_x
float64 rod_load_y
# Magnitude of the rod load at the turning point [N].
float64 rod_load

# Position error against the dead centre of this side: x_p - (-r) for BDC, x_p - (+r) for TDC [m].
float64 position_error

# Pulse heights chosen for the next launch phases [N]: positive (from BDC side), negative (from TDC side).
float64 pulse_height_positive
float64 pulse_height_negative

# True when the crank rotates continuously (passes its dead centres) [-].
bool rotating

# Direction of rotation: +1 counter-clockwise (theta rising), -1 clockwise, 0 not rotating [-].
int8 direction

# Period of the cycle that ended here (time since the previous turning point of the same side) [s];
# 0 when unknown (first turning point of a side).
float64 period

# Frequency of that cycle, 1/period [Hz]; 0 when unknown.
float64 frequency
