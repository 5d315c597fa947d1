"""Compiled (numba) model terms and kinematics shared by every controller kernel.

The numbers come from one ``VehicleModel`` (the nominal model, never a private copy of
parameters): ``pack_model`` flattens its M, damping, weight, buoyancy, CG and CB into one
float64 vector ``P`` so kernel calls unbox few arguments. The formulas are those of
``rovpilot.vehicle.gnc`` / ``VehicleModel`` (tests hold the two together to 1e-12).

Frames: ``eta`` NED pose, ``nu`` body velocity, angles in radians, SI units.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rovpilot.vehicle.kernels import rotation_zyx
from rovpilot.vehicle.model import VehicleModel
from rovpilot.vehicle.params import FloatArray

# Offsets into the packed nominal-model vector P.
P_M = 0  # M (6x6 row-major)
P_DL = 36  # linear damping (6)
P_DQ = 42  # quadratic damping (6)
P_W = 48  # weight (N)
P_B = 49  # buoyancy (N)
P_RG = 50  # CG (3, body, m)
P_RB = 53  # CB (3, body, m)
P_SIZE = 56


def pack_model(model: VehicleModel) -> FloatArray:
    """Flatten the nominal model terms of ``model`` into the kernels' vector ``P``."""
    p = model.params
    P = np.zeros(P_SIZE)
    P[P_M : P_M + 36] = model.M.ravel()
    P[P_DL : P_DL + 6] = model.D_lin
    P[P_DQ : P_DQ + 6] = model.D_quad
    P[P_W] = p.weight
    P[P_B] = p.buoyancy
    P[P_RG : P_RG + 3] = p.r_g
    P[P_RB : P_RB + 3] = p.r_b
    return P


@numba.njit(cache=True)
def wrap_angle(a: float) -> float:
    """Smallest signed angle in (-pi, pi] (rad), as ``gnc.ssa``."""
    return math.pi - ((math.pi - a) % (2.0 * math.pi))


@numba.njit(cache=True)
def tracking_error(eta: FloatArray, eta_d: FloatArray, e: FloatArray) -> None:
    """e = eta_d - eta (NED), angles wrapped to (-pi, pi]."""
    for i in range(3):
        e[i] = eta_d[i] - eta[i]
    for i in range(3, 6):
        e[i] = wrap_angle(eta_d[i] - eta[i])


@numba.njit(cache=True)
def kinematics(eta: FloatArray, nu: FloatArray, J: FloatArray, Jinv: FloatArray,
               Jdot: FloatArray) -> None:
    """Fill J(eta), J(eta)^-1 and dJ/dt (6x6 each) along body velocity ``nu``.

    Same formulas as ``gnc.J``, ``gnc.J_inv``, ``gnc.J_dot``; caller guarantees
    |cos(theta)| > 0 (controllers refuse poses near pitch +-90 deg before calling).
    """
    phi, theta, psi = eta[3], eta[4], eta[5]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    tth = sth / cth
    for i in range(6):
        for j in range(6):
            J[i, j] = 0.0
            Jinv[i, j] = 0.0
            Jdot[i, j] = 0.0
    rotation_zyx(phi, theta, psi, J[:3, :3])
    J[3, 3] = 1.0
    J[3, 4] = sphi * tth
    J[3, 5] = cphi * tth
    J[4, 4] = cphi
    J[4, 5] = -sphi
    J[5, 4] = sphi / cth
    J[5, 5] = cphi / cth
    for i in range(3):
        for j in range(3):
            Jinv[i, j] = J[j, i]
    Jinv[3, 3] = 1.0
    Jinv[3, 5] = -sth
    Jinv[4, 4] = cphi
    Jinv[4, 5] = cth * sphi
    Jinv[5, 4] = -sphi
    Jinv[5, 5] = cth * cphi
    # d/dt R = R S(omega)
    p, q, r = nu[3], nu[4], nu[5]
    for i in range(3):
        r0, r1, r2 = J[i, 0], J[i, 1], J[i, 2]
        Jdot[i, 0] = r1 * r - r2 * q
        Jdot[i, 1] = -r0 * r + r2 * p
        Jdot[i, 2] = r0 * q - r1 * p
    phid = p + (sphi * q + cphi * r) * tth
    thd = cphi * q - sphi * r
    sec2 = 1.0 / (cth * cth)
    Jdot[3, 4] = cphi * tth * phid + sphi * sec2 * thd
    Jdot[3, 5] = -sphi * tth * phid + cphi * sec2 * thd
    Jdot[4, 4] = -sphi * phid
    Jdot[4, 5] = -cphi * phid
    Jdot[5, 4] = cphi / cth * phid + sphi * sth * sec2 * thd
    Jdot[5, 5] = -sphi / cth * phid + cphi * sth * sec2 * thd


@numba.njit(cache=True)
def matvec(A: FloatArray, x: FloatArray, out: FloatArray) -> None:
    """out = A x for a 6x6 A."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += A[i, j] * x[j]
        out[i] = acc


@numba.njit(cache=True)
def matvec_t(A: FloatArray, x: FloatArray, out: FloatArray) -> None:
    """out = A^T x for a 6x6 A."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += A[j, i] * x[j]
        out[i] = acc


@numba.njit(cache=True)
def coriolis_times(P: FloatArray, nu: FloatArray, x: FloatArray, out: FloatArray) -> None:
    """out = C(nu) x with C = m2c(M, nu) (Fossen 2021 eq. 3.46) of the nominal total M."""
    a0 = a1 = a2 = b0 = b1 = b2 = 0.0
    for j in range(6):
        nj = nu[j]
        a0 += 0.5 * (P[P_M + j] + P[P_M + 6 * j]) * nj
        a1 += 0.5 * (P[P_M + 6 + j] + P[P_M + 6 * j + 1]) * nj
        a2 += 0.5 * (P[P_M + 12 + j] + P[P_M + 6 * j + 2]) * nj
        b0 += 0.5 * (P[P_M + 18 + j] + P[P_M + 6 * j + 3]) * nj
        b1 += 0.5 * (P[P_M + 24 + j] + P[P_M + 6 * j + 4]) * nj
        b2 += 0.5 * (P[P_M + 30 + j] + P[P_M + 6 * j + 5]) * nj
    # C = [[0, -S(a)], [-S(a), -S(b)]] and -S(a) w = w x a
    x0, x1, x2, x3, x4, x5 = x[0], x[1], x[2], x[3], x[4], x[5]
    out[0] = x4 * a2 - x5 * a1
    out[1] = x5 * a0 - x3 * a2
    out[2] = x3 * a1 - x4 * a0
    out[3] = (x1 * a2 - x2 * a1) + (x4 * b2 - x5 * b1)
    out[4] = (x2 * a0 - x0 * a2) + (x5 * b0 - x3 * b2)
    out[5] = (x0 * a1 - x1 * a0) + (x3 * b1 - x4 * b0)


@numba.njit(cache=True)
def restoring(P: FloatArray, eta: FloatArray, out: FloatArray) -> None:
    """out = g(eta), body-frame restoring forces and moments (``gnc.gvect``)."""
    W, B = P[P_W], P[P_B]
    phi, theta = eta[3], eta[4]
    sth, cth = math.sin(theta), math.cos(theta)
    sphi, cphi = math.sin(phi), math.cos(phi)
    gx = P[P_RG] * W - P[P_RB] * B
    gy = P[P_RG + 1] * W - P[P_RB + 1] * B
    gz = P[P_RG + 2] * W - P[P_RB + 2] * B
    out[0] = (W - B) * sth
    out[1] = -(W - B) * cth * sphi
    out[2] = -(W - B) * cth * cphi
    out[3] = -gy * cth * cphi + gz * cth * sphi
    out[4] = gz * sth + gx * cth * cphi
    out[5] = -gx * cth * sphi - gy * sth


@numba.njit(cache=True)
def reference_velocity_tau(
    P: FloatArray,
    eta: FloatArray,
    nu: FloatArray,
    eta_r_dot: FloatArray,
    a_r: FloatArray,
    ned_term: FloatArray,
    J: FloatArray,
    Jinv: FloatArray,
    Jdot: FloatArray,
    tau: FloatArray,
) -> None:
    """tau = M v_r_dot + C(nu) v_r + D(nu) v_r + g(eta) + J^T ned_term (body, N / N m).

    v_r = J^-1 eta_r_dot, v_r_dot = J^-1 (a_r - J_dot v_r): the reference-velocity form
    (Slotine-Li) with NED reference rate ``eta_r_dot`` and acceleration ``a_r``. With
    eta_r_dot = J nu it is plain inverse dynamics for the NED acceleration ``a_r``.
    """
    v_r = np.empty(6)
    tmp = np.empty(6)
    v_r_dot = np.empty(6)
    matvec(Jinv, eta_r_dot, v_r)
    matvec(Jdot, v_r, tmp)
    for i in range(6):
        tmp[i] = a_r[i] - tmp[i]
    matvec(Jinv, tmp, v_r_dot)
    coriolis_times(P, nu, v_r, tau)
    restoring(P, eta, tmp)
    for i in range(6):
        acc = tau[i] + tmp[i] + (P[P_DL + i] + P[P_DQ + i] * abs(nu[i])) * v_r[i]
        for j in range(6):
            acc += P[P_M + 6 * i + j] * v_r_dot[j]
        tau[i] = acc
    matvec_t(J, ned_term, tmp)
    for i in range(6):
        tau[i] += tmp[i]


@numba.njit(cache=True)
def tracking_state(eta: FloatArray, nu: FloatArray, eta_d: FloatArray,
                   eta_d_dot: FloatArray, J: FloatArray, Jinv: FloatArray, Jdot: FloatArray,
                   e: FloatArray, e_dot: FloatArray) -> None:
    """The start of every controller step: J(eta), J^-1, J_dot into J, Jinv, Jdot; the NED
    tracking error e = eta_d - eta (angles wrapped) and its rate e_dot = eta_d_dot - J nu."""
    kinematics(eta, nu, J, Jinv, Jdot)
    tracking_error(eta, eta_d, e)
    matvec(J, nu, e_dot)
    for i in range(6):
        e_dot[i] = eta_d_dot[i] - e_dot[i]
