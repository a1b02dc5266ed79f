"""Crank geometry of the paper's Fig. 1a (Eq. 1 and 3), SI units, REP-103 axes.

Frame: origin at the crank pivot, x along the slider towards the piston (towards TDC), y up in
the mechanism plane, θ counter-clockwise from +x. Crank pin A = (r cos θ, r sin θ); piston pin
B = (r cos θ + a, 0); rod centre of mass G = (A + B)/2 (uniform rod, as the paper assumes).

Every function takes a float or a numpy array for ``theta`` (numpy ufuncs broadcast) and any
object with attributes ``r`` and ``l`` [m] (normally a
:class:`~slidercrank_model.physical_params.PlantParams`).
Derivatives are with respect to θ; multiply by θ̇ (and add θ̈ terms) for time derivatives.
"""

from __future__ import annotations

from typing import Protocol, TypeVar

import numpy as np
import numpy.typing as npt

Angle = TypeVar("Angle", float, npt.NDArray[np.float64])


class Geometry(Protocol):
    """Anything with the crank radius ``r`` and rod length ``l`` [m] (read-only is enough)."""

    @property
    def r(self) -> float: ...

    @property
    def l(self) -> float: ...  # noqa: E743 (the paper's symbol)


def a(theta: Angle, p: Geometry) -> Angle:
    """a = √(l² − r² sin² θ) [m], horizontal extent of the rod (Eq. 3); a = l cos φ."""
    s = np.sin(theta)
    return np.sqrt(p.l * p.l - p.r * p.r * s * s)


def da_dtheta(theta: Angle, p: Geometry) -> Angle:
    """da/dθ = −r² sin θ cos θ / a [m/rad] (Eq. 3)."""
    return -p.r * p.r * np.sin(theta) * np.cos(theta) / a(theta, p)


def d2a_dtheta2(theta: Angle, p: Geometry) -> Angle:
    """d²a/dθ² = −r² cos 2θ / a − (da/dθ)² / a [m/rad²]."""
    aa = a(theta, p)
    ap = -p.r * p.r * np.sin(theta) * np.cos(theta) / aa
    return -(p.r * p.r * np.cos(2.0 * theta) + ap * ap) / aa


def x_p(theta: Angle, p: Geometry) -> Angle:
    """Piston position x_p = r cos θ + a − l [m] (Eq. 1, Δx); +r at TDC, −r at BDC."""
    return p.r * np.cos(theta) + a(theta, p) - p.l


def dx_p_dtheta(theta: Angle, p: Geometry) -> Angle:
    """dx_p/dθ = −r sin θ − r² sin θ cos θ / a [m/rad]; v_p = (dx_p/dθ) θ̇ (Eq. 1)."""
    return -p.r * np.sin(theta) + da_dtheta(theta, p)


def d2x_p_dtheta2(theta: Angle, p: Geometry) -> Angle:
    """d²x_p/dθ² = −r cos θ + d²a/dθ² [m/rad²]."""
    return -p.r * np.cos(theta) + d2a_dtheta2(theta, p)


def phi(theta: Angle, p: Geometry) -> Angle:
    """Connecting rod angle φ [rad] with l sin φ = r sin θ (Appendix A); |φ| < π/2.

    φ is the angle of the rod above the slider axis, measured at the piston pin towards the
    crank pin, so the rod's angular velocity about +z is −φ̇.
    """
    return np.arcsin(p.r * np.sin(theta) / p.l)


def dphi_dtheta(theta: Angle, p: Geometry) -> Angle:
    """dφ/dθ = r cos θ / a [-] (Eq. 1: φ̇ = r cos θ θ̇ / (l √(1 − (r/l)² sin² θ)))."""
    return p.r * np.cos(theta) / a(theta, p)


def d2phi_dtheta2(theta: Angle, p: Geometry) -> Angle:
    """d²φ/dθ² = (−r sin θ a − (da/dθ) r cos θ) / a² [1/rad] (the bracket of Eq. 2's I_l term)."""
    aa = a(theta, p)
    return (-p.r * np.sin(theta) * aa - da_dtheta(theta, p) * p.r * np.cos(theta)) / (aa * aa)


def rod_com(theta: Angle, p: Geometry) -> tuple[Angle, Angle]:
    """Rod centre of mass (x_G, y_G) = (r cos θ + a/2, (r/2) sin θ) [m]."""
    return p.r * np.cos(theta) + 0.5 * a(theta, p), 0.5 * p.r * np.sin(theta)


def rod_com_dtheta(theta: Angle, p: Geometry) -> tuple[Angle, Angle]:
    """(dx_G/dθ, dy_G/dθ) = (−r sin θ + ½ da/dθ, (r/2) cos θ) [m/rad].

    v_l² of Eq. 1 is (dx_G/dθ² + dy_G/dθ²) θ̇²: the paper's (r sin θ + ½ r² sin θ cos θ / a) is
    −dx_G/dθ.
    """
    return -p.r * np.sin(theta) + 0.5 * da_dtheta(theta, p), 0.5 * p.r * np.cos(theta)


def rod_com_dtheta2(theta: Angle, p: Geometry) -> tuple[Angle, Angle]:
    """(d²x_G/dθ², d²y_G/dθ²) = (−r cos θ + ½ d²a/dθ², −(r/2) sin θ) [m/rad²]."""
    return -p.r * np.cos(theta) + 0.5 * d2a_dtheta2(theta, p), -0.5 * p.r * np.sin(theta)


def crank_pin(theta: Angle, p: Geometry) -> tuple[Angle, Angle]:
    """Crank pin A = (r cos θ, r sin θ) [m]."""
    return p.r * np.cos(theta), p.r * np.sin(theta)


def piston_pin(theta: Angle, p: Geometry) -> Angle:
    """x coordinate of the piston pin B (its y is 0), r cos θ + a [m] = x_p + l."""
    return p.r * np.cos(theta) + a(theta, p)
