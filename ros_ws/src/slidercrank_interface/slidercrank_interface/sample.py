"""One plant instant: the value that crosses from the plant to the controller.

The same dataclass is produced by the offline plant core, rebuilt from the
JointState + WrenchStamped pair by the controller node, and read back from bags,
so an offline run and a run through the ROS graph feed the controller identical
numbers.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample of the mechanism, SI units, REP-103 axes.

    Axes: x along the slider axis, positive from the crank pivot towards the
    piston (towards TDC); y perpendicular in the mechanism plane, up (gravity
    acts along -y); z out of the plane, so the crank angle is positive
    counter-clockwise.
    """

    t: float
    """Time of the sample [s] (simulated time in lockstep, wall time in realtime)."""
    theta: float
    """Crank angle [rad], 0 at TDC, pi at BDC, unwrapped (it counts revolutions)."""
    theta_dot: float
    """Crank angular velocity [rad/s]."""
    x_p: float
    """Piston position [m], 0 at half stroke, +r at TDC, -r at BDC."""
    v_p: float
    """Piston velocity [m/s]."""
    rod_load_x: float
    """Force of the connecting rod on the piston at the pin, along x [N]."""
    rod_load_y: float
    """Force of the connecting rod on the piston at the pin, along y [N]."""
    force: float
    """Actuator force applied on the slider during the step that ended here [N]."""

    @property
    def rod_load(self) -> float:
        """Magnitude of the rod load [N]."""
        return (self.rod_load_x**2 + self.rod_load_y**2) ** 0.5
