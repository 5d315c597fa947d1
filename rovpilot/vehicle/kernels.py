"""Compiled (numba) plant kernel: RK4 of the 6-DOF model with thruster states.

The state vector is ``x = [eta (6), nu (6), f (n)]``: NED pose, body velocity and the
actual thrust of each thruster (N). Parameters travel in one flat float64 array ``P``
laid out by ``pack_params`` (offsets below), so a kernel call unboxes few arguments.
The plain-numpy reference of the same model is ``rovpilot.vehicle.model.VehicleModel``
with ``rovpilot.vehicle.plant.ReferencePlant``; tests hold the two together.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rovpilot.vehicle.params import FloatArray
from rovpilot.vehicle.supply import common_scale

# Offsets into the packed parameter vector P.
O_M = 0  # total inertia M (6x6, row-major)
O_MINV = 36  # M^-1
O_MRB = 72  # rigid-body inertia (for the current-relative split)
O_MA = 108  # added mass
O_DL = 144  # linear damping (6)
O_DQ = 150  # quadratic damping (6)
O_W = 156  # weight (N)
O_BU = 157  # buoyancy (N)
O_RG = 158  # CG (3, body, m)
O_RB = 161  # CB (3, body, m)
O_VC = 164  # water current (3, NED, m/s)
O_TAU = 167  # thruster time constant (s)
O_SLEW = 168  # thruster slew limit (N/s)
O_FMAXF = 169  # max forward thrust (N)
O_FMAXR = 170  # max reverse thrust (N, positive)
O_CF = 171  # forward current coefficient: I = CF |F|^PF (A)
O_PF = 172
O_CR = 173  # reverse current coefficient: I = CR |F|^PR (A)
O_PR = 174
O_ILIM = 175  # supply current limit (A, all thrusters)
O_N = 176  # thruster count
O_B = 177  # thrust matrix B (6 x n, row-major)

# Layout of the per-step output vector: nu_dot, tau_applied, current, supply scale.
OUT_NUDOT = 0
OUT_TAU = 6
OUT_CURRENT = 12
OUT_SCALE = 13
OUT_SIZE = 14


def packed_size(n_thrusters: int) -> int:
    """Length of P for ``n_thrusters`` thrusters."""
    return O_B + 6 * n_thrusters


@numba.njit(cache=True)
def rotation_zyx(phi: float, theta: float, psi: float, R: FloatArray) -> None:
    """Write Rzyx(phi, theta, psi) (body -> NED, as ``gnc.Rzyx``) into the 3x3 ``R``."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    R[0, 0] = cpsi * cth
    R[0, 1] = -spsi * cphi + cpsi * sth * sphi
    R[0, 2] = spsi * sphi + cpsi * cphi * sth
    R[1, 0] = spsi * cth
    R[1, 1] = cpsi * cphi + sphi * sth * spsi
    R[1, 2] = -cpsi * sphi + sth * spsi * cphi
    R[2, 0] = -sth
    R[2, 1] = cth * sphi
    R[2, 2] = cth * cphi


@numba.njit(cache=True)
def _coriolis_force(P: FloatArray, o: int, nu: FloatArray, out: FloatArray) -> None:
    """out += C(nu) nu for the inertia matrix stored at P[o:o+36] (Fossen's m2c)."""
    a = np.empty(3)
    b = np.empty(3)
    for i in range(3):
        s1 = 0.0
        s2 = 0.0
        for j in range(6):
            s1 += 0.5 * (P[o + 6 * i + j] + P[o + 6 * j + i]) * nu[j]
            s2 += 0.5 * (P[o + 6 * (i + 3) + j] + P[o + 6 * j + i + 3]) * nu[j]
        a[i] = s1
        b[i] = s2
    # C = [[0, -S(a)], [-S(a), -S(b)]];  -S(a) w = -(a x w) = w x a
    v1x, v1y, v1z = nu[0], nu[1], nu[2]
    v2x, v2y, v2z = nu[3], nu[4], nu[5]
    out[0] += v2y * a[2] - v2z * a[1]
    out[1] += v2z * a[0] - v2x * a[2]
    out[2] += v2x * a[1] - v2y * a[0]
    out[3] += (v1y * a[2] - v1z * a[1]) + (v2y * b[2] - v2z * b[1])
    out[4] += (v1z * a[0] - v1x * a[2]) + (v2z * b[0] - v2x * b[2])
    out[5] += (v1x * a[1] - v1y * a[0]) + (v2x * b[1] - v2y * b[0])


_common_scale = numba.njit(cache=True)(common_scale)


@numba.njit(cache=True)
def thrust_target(P: FloatArray, cmd: FloatArray, f_target: FloatArray) -> float:
    """Clamp commanded thrusts to the thruster limits, then scale all of them by one factor
    so the total supply current stays within the limit (``supply.common_scale``). Writes
    ``f_target``; returns the supply scale factor in (0, 1]."""
    n = int(P[O_N])
    fmaxf, fmaxr = P[O_FMAXF], P[O_FMAXR]
    i_fwd = 0.0
    i_rev = 0.0
    for i in range(n):
        f = cmd[i]
        if not math.isfinite(f):
            f = 0.0
        f = min(max(f, -fmaxr), fmaxf)
        f_target[i] = f
        if f >= 0.0:
            i_fwd += P[O_CF] * f ** P[O_PF]
        else:
            i_rev += P[O_CR] * (-f) ** P[O_PR]
    s = _common_scale(i_fwd, P[O_PF], i_rev, P[O_PR], P[O_ILIM])
    if s < 1.0:
        for i in range(n):
            f_target[i] *= s
    return s


@numba.njit(cache=True)
def supply_current(P: FloatArray, f: FloatArray) -> float:
    """Total thruster current (A) drawn for actual thrusts ``f`` (N)."""
    n = int(P[O_N])
    total = 0.0
    for i in range(n):
        fi = f[i]
        total += P[O_CF] * fi ** P[O_PF] if fi >= 0.0 else P[O_CR] * (-fi) ** P[O_PR]
    return total


@numba.njit(cache=True)
def derivative(
    P: FloatArray,
    x: FloatArray,
    f_target: FloatArray,
    tau_ext: FloatArray,
    ideal: bool,
    xdot: FloatArray,
    tau_out: FloatArray,
) -> None:
    """xdot = d/dt [eta, nu, f]. ``tau_ext``: disturbance (6, body) plus, for ``ideal``
    actuation, the commanded tau itself (then thrust states are frozen). Writes the
    generalized thruster force B f into ``tau_out``."""
    n = int(P[O_N])
    phi, theta, psi = x[3], x[4], x[5]
    R = np.empty((3, 3))
    rotation_zyx(phi, theta, psi, R)
    nu = x[6:12]
    # eta_dot = J(eta) nu
    for i in range(3):
        xdot[i] = R[i, 0] * nu[0] + R[i, 1] * nu[1] + R[i, 2] * nu[2]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    p, q, r = nu[3], nu[4], nu[5]
    xdot[3] = p + (sphi * q + cphi * r) * sth / cth
    xdot[4] = cphi * q - sphi * r
    xdot[5] = (sphi * q + cphi * r) / cth
    # relative velocity to the water: nu_r = nu - [R^T v_c; 0]
    nu_r = np.empty(6)
    vcx, vcy, vcz = P[O_VC], P[O_VC + 1], P[O_VC + 2]
    for i in range(3):
        nu_r[i] = nu[i] - (R[0, i] * vcx + R[1, i] * vcy + R[2, i] * vcz)
        nu_r[i + 3] = nu[i + 3]
    # forces: tau = B f + tau_ext
    rhs = np.empty(6)
    for i in range(6):
        s = tau_ext[i]
        if not ideal:
            t = 0.0
            for k in range(n):
                t += P[O_B + i * n + k] * x[12 + k]
            tau_out[i] = t
            s += t
        else:
            tau_out[i] = 0.0
        rhs[i] = s
    # - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta)
    cor = np.zeros(6)
    has_current = vcx != 0.0 or vcy != 0.0 or vcz != 0.0
    if has_current:
        _coriolis_force(P, O_MRB, nu, cor)
        _coriolis_force(P, O_MA, nu_r, cor)
    else:
        _coriolis_force(P, O_M, nu, cor)
    W, Bu = P[O_W], P[O_BU]
    rg0, rg1, rg2 = P[O_RG], P[O_RG + 1], P[O_RG + 2]
    rb0, rb1, rb2 = P[O_RB], P[O_RB + 1], P[O_RB + 2]
    g = np.empty(6)
    g[0] = (W - Bu) * sth
    g[1] = -(W - Bu) * cth * sphi
    g[2] = -(W - Bu) * cth * cphi
    g[3] = -(rg1 * W - rb1 * Bu) * cth * cphi + (rg2 * W - rb2 * Bu) * cth * sphi
    g[4] = (rg2 * W - rb2 * Bu) * sth + (rg0 * W - rb0 * Bu) * cth * cphi
    g[5] = -(rg0 * W - rb0 * Bu) * cth * sphi - (rg1 * W - rb1 * Bu) * sth
    for i in range(6):
        vr = nu_r[i]
        rhs[i] -= cor[i] + (P[O_DL + i] + P[O_DQ + i] * abs(vr)) * vr + g[i]
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += P[O_MINV + 6 * i + j] * rhs[j]
        xdot[6 + i] = acc
    # thruster states: first-order lag with slew limit
    if ideal:
        for k in range(n):
            xdot[12 + k] = 0.0
    else:
        T, slew = P[O_TAU], P[O_SLEW]
        for k in range(n):
            rate = (f_target[k] - x[12 + k]) / T
            xdot[12 + k] = min(max(rate, -slew), slew)


@numba.njit(cache=True)
def rk4_steps(
    P: FloatArray,
    x: FloatArray,
    command: FloatArray,
    disturbance: FloatArray,
    dt: float,
    steps: int,
    ideal: bool,
    out: FloatArray,
) -> None:
    """Advance ``x`` in place by ``steps`` RK4 steps of ``dt`` seconds.

    ``command``: thrust commands (n, N) or, for ``ideal``, tau (6, body). ``disturbance``:
    (steps, 6) body-frame disturbance rows, one per step (held over the step). ``out``
    receives nu_dot, the applied tau (thrusters + ideal command, without disturbance),
    the total thruster current and the supply scale of the last step.
    """
    n = int(P[O_N])
    m = x.shape[0]
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    xs = np.empty(m)
    tau_ext = np.empty(6)
    tau_b = np.empty(6)
    f_target = np.zeros(n)
    scale = 1.0
    if not ideal:
        scale = thrust_target(P, command, f_target)
    for step in range(steps):
        for i in range(6):
            tau_ext[i] = disturbance[step, i] + (command[i] if ideal else 0.0)
        derivative(P, x, f_target, tau_ext, ideal, k1, tau_b)
        if step == steps - 1:
            for i in range(6):
                out[OUT_TAU + i] = tau_b[i] + (command[i] if ideal else 0.0)
        for i in range(m):
            xs[i] = x[i] + 0.5 * dt * k1[i]
        derivative(P, xs, f_target, tau_ext, ideal, k2, tau_b)
        for i in range(m):
            xs[i] = x[i] + 0.5 * dt * k2[i]
        derivative(P, xs, f_target, tau_ext, ideal, k3, tau_b)
        for i in range(m):
            xs[i] = x[i] + dt * k3[i]
        derivative(P, xs, f_target, tau_ext, ideal, k4, tau_b)
        for i in range(m):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    # acceleration at the new state, for IMU models
    for i in range(6):
        tau_ext[i] = disturbance[steps - 1, i] + (command[i] if ideal else 0.0)
    derivative(P, x, f_target, tau_ext, ideal, k1, tau_b)
    for i in range(6):
        out[OUT_NUDOT + i] = k1[6 + i]
    out[OUT_CURRENT] = 0.0 if ideal else supply_current(P, x[12 : 12 + n])
    out[OUT_SCALE] = scale
