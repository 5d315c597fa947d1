"""The one copy of the vehicle physics: constants, rotations and angle wrapping, the
model terms g(eta) and C(nu), and the packed-model layout the numba kernels read.

Everything here is a numba ``njit`` function (callable from numpy code and from other
kernels alike) or a plain constant; the numpy API in ``rovpilot.vehicle.gnc``, the plant
and controller kernels, the recorder, the analysis and firmware_sim all call these.
Frames: NED world, FRD body; SI units; angles in radians.
"""
