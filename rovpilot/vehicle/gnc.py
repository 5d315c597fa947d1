"""Pure guidance-navigation-control helpers (after Fossen's GNC library).

Conventions: world frame NED, body frame FRD (x forward, y starboard, z down), SI units,
angles in radians. ``eta = [x, y, z, phi, theta, psi]`` is the NED pose, ``nu = [u, v, w,
p, q, r]`` the body-frame velocity. Every function here is free of state and I/O.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def ssa(angle: ArrayLike) -> FloatArray | float:
    """Smallest signed angle: wrap ``angle`` (rad) to the interval (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def Smtrx(a: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix S(a) with S(a) b = a x b, for a 3-vector ``a``."""
    x, y, z = np.asarray(a, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def Rzyx(phi: float, theta: float, psi: float) -> FloatArray:
    """Rotation body -> NED for zyx Euler angles (rad): v_ned = Rzyx @ v_body."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def Tzyx(phi: float, theta: float) -> FloatArray:
    """Euler-rate transform: [phi_dot, theta_dot, psi_dot] = Tzyx @ [p, q, r].

    Singular at theta = +-pi/2; raises ``ValueError`` within 1e-6 rad of it.
    """
    cth = math.cos(theta)
    if abs(cth) < 1e-6:
        raise ValueError(f"Tzyx is singular at theta = {theta:.6f} rad (pitch +-90 deg)")
    cphi, sphi = math.cos(phi), math.sin(phi)
    tth = math.tan(theta)
    return np.array(
        [
            [1.0, sphi * tth, cphi * tth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def J(eta: ArrayLike) -> FloatArray:
    """6-DOF kinematic transform J(eta) = blkdiag(Rzyx, Tzyx): eta_dot = J(eta) @ nu."""
    e = np.asarray(eta, dtype=float)
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(e[3], e[4], e[5])
    out[3:, 3:] = Tzyx(e[3], e[4])
    return out


def J_inv(eta: ArrayLike) -> FloatArray:
    """Inverse of J(eta): nu = J_inv(eta) @ eta_dot (rotation transposed, T inverted)."""
    e = np.asarray(eta, dtype=float)
    phi, theta = e[3], e[4]
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(phi, theta, e[5]).T
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    out[3:, 3:] = np.array(
        [[1.0, 0.0, -sth], [0.0, cphi, cth * sphi], [0.0, -sphi, cth * cphi]]
    )
    return out


def J_dot(eta: ArrayLike, nu: ArrayLike) -> FloatArray:
    """Time derivative of J(eta) along the motion with body velocity ``nu`` (1/s)."""
    e = np.asarray(eta, dtype=float)
    n = np.asarray(nu, dtype=float)
    phi, theta = e[3], e[4]
    out = np.zeros((6, 6))
    R = Rzyx(phi, theta, e[5])
    out[:3, :3] = R @ Smtrx(n[3:])
    eta_dot_ang = Tzyx(phi, theta) @ n[3:]
    phid, thd = eta_dot_ang[0], eta_dot_ang[1]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    tth = sth / cth
    sec2 = 1.0 / (cth * cth)
    out[3:, 3:] = np.array(
        [
            [0.0, cphi * tth * phid + sphi * sec2 * thd, -sphi * tth * phid + cphi * sec2 * thd],
            [0.0, -sphi * phid, -cphi * phid],
            [
                0.0,
                cphi / cth * phid + sphi * sth * sec2 * thd,
                -sphi / cth * phid + cphi * sth * sec2 * thd,
            ],
        ]
    )
    return out


def m2c(M: ArrayLike, nu: ArrayLike) -> FloatArray:
    """Coriolis-centripetal matrix C(nu) from a 6x6 inertia matrix (Fossen 2021, eq. 3.46).

    Skew-symmetric for any ``nu``, so ``nu @ C @ nu == 0``: Coriolis forces do no work.
    Valid for the rigid-body and the added-mass parts alike (and for their sum).
    """
    Ms = 0.5 * (np.asarray(M, dtype=float) + np.asarray(M, dtype=float).T)
    n = np.asarray(nu, dtype=float)
    dt_dnu1 = Ms[:3, :3] @ n[:3] + Ms[:3, 3:] @ n[3:]
    dt_dnu2 = Ms[3:, :3] @ n[:3] + Ms[3:, 3:] @ n[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -Smtrx(dt_dnu1)
    C[3:, :3] = -Smtrx(dt_dnu1)
    C[3:, 3:] = -Smtrx(dt_dnu2)
    return C


def gvect(
    W: float, B: float, theta: float, phi: float, r_bg: ArrayLike, r_bb: ArrayLike
) -> FloatArray:
    """Restoring forces g(eta) in body frame (N, N m) from weight W and buoyancy B (N).

    ``r_bg`` and ``r_bb`` are the centres of gravity and buoyancy in the body frame (m).
    Enters the model on the left: M nu_dot + C nu + D nu + g = tau.
    """
    rg = np.asarray(r_bg, dtype=float)
    rb = np.asarray(r_bb, dtype=float)
    sth, cth = math.sin(theta), math.cos(theta)
    sphi, cphi = math.sin(phi), math.cos(phi)
    return np.array(
        [
            (W - B) * sth,
            -(W - B) * cth * sphi,
            -(W - B) * cth * cphi,
            -(rg[1] * W - rb[1] * B) * cth * cphi + (rg[2] * W - rb[2] * B) * cth * sphi,
            (rg[2] * W - rb[2] * B) * sth + (rg[0] * W - rb[0] * B) * cth * cphi,
            -(rg[0] * W - rb[0] * B) * cth * sphi - (rg[1] * W - rb[1] * B) * sth,
        ]
    )


def rigid_body_mass(mass: float, inertia_cg: ArrayLike, r_bg: ArrayLike) -> FloatArray:
    """Rigid-body inertia matrix M_RB about the body origin (kg, kg m^2).

    ``inertia_cg`` is the 3x3 inertia tensor about the centre of gravity ``r_bg`` (m).
    """
    S = Smtrx(r_bg)
    Ig = np.asarray(inertia_cg, dtype=float)
    M = np.zeros((6, 6))
    M[:3, :3] = mass * np.eye(3)
    M[:3, 3:] = -mass * S
    M[3:, :3] = mass * S
    M[3:, 3:] = Ig - mass * S @ S
    return M
