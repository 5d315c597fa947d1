"""The packed vehicle model: one float64 vector with named offsets, read by every numba
kernel (plant and controllers). The plant appends its actuator block after
``MODEL_SIZE`` (see ``rovpilot.vehicle.kernels``); controllers pack the model part only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rovpilot.physics.rotation import FloatArray

if TYPE_CHECKING:
    from rovpilot.vehicle.model import VehicleModel

M = 0  # total inertia M = M_RB + M_A (6x6 row-major, kg, kg m^2)
MINV = 36  # M^-1 (6x6 row-major)
MRB = 72  # rigid-body inertia M_RB (6x6, for the current-relative split)
MA = 108  # added mass M_A (6x6)
DL = 144  # linear damping (6, N s/m, N m s/rad)
DQ = 150  # quadratic damping (6)
W = 156  # weight (N)
BU = 157  # buoyancy (N)
RG = 158  # centre of gravity (3, body, m)
RB = 161  # centre of buoyancy (3, body, m)
MODEL_SIZE = 164


def pack_model(model: VehicleModel, size: int = MODEL_SIZE) -> FloatArray:
    """The model terms of ``model`` at the offsets above, in a zeroed vector of ``size``
    (>= MODEL_SIZE; the plant asks for room for its actuator block)."""
    if size < MODEL_SIZE:
        raise ValueError(f"packed model needs {MODEL_SIZE} entries, got {size}")
    p = model.params
    P = np.zeros(size)
    P[M : M + 36] = model.M.ravel()
    P[MINV : MINV + 36] = model.M_inv.ravel()
    P[MRB : MRB + 36] = model.M_RB.ravel()
    P[MA : MA + 36] = model.M_A.ravel()
    P[DL : DL + 6] = model.D_lin
    P[DQ : DQ + 6] = model.D_quad
    P[W] = p.weight
    P[BU] = p.buoyancy
    P[RG : RG + 3] = p.r_g
    P[RB : RB + 3] = p.r_b
    return P
