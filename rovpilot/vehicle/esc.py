"""The ESC side of a thruster: integer pulse widths (us) as they go out on RC channels, and
the thrust a T200 gives for them. One copy, used by the control step (commands), the
in-process plant input and firmware_sim's servo outputs.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rovpilot.typedefs import FloatArray
from rovpilot.vehicle import t200

IntArray = NDArray[np.int64]

#: Neutral pulse (us): zero thrust, the command on every exit path.
NEUTRAL_US = 1500
#: The pulse range a Basic ESC accepts and the daemon commands (us).
PWM_MIN_US, PWM_MAX_US = 1100, 1900
#: Pulses shorter than this are "no pulse": the ESC stops the thruster.
MIN_VALID_PULSE_US = 800
#: Half-width (us) of the ESC's dead band around NEUTRAL_US: no thrust at any supply
#: voltage (the T200 data are zero within +/-28 us at 20 V, +/-44 us at 10 V).
DEAD_BAND_US = 25


def pwm_command(thrust_n: ArrayLike, voltage: float) -> IntArray:
    """Integer pulse widths (us, within PWM_MIN_US..PWM_MAX_US) that command ``thrust_n``
    (N, + = along the thruster's direction) at supply ``voltage`` (V)."""
    pwm = np.asarray(t200.pwm_from_thrust(thrust_n, voltage), dtype=np.float64)
    # np.minimum/np.maximum: np.clip's result without its wrapper's cost (every period)
    return np.minimum(np.maximum(np.rint(pwm), PWM_MIN_US), PWM_MAX_US).astype(np.int64)


def thrust_from_pulses(pulses: ArrayLike, voltage: float) -> FloatArray:
    """Thrust (N) of each T200 for ESC pulse widths (us); 0 (no pulse) gives 0 N."""
    p = np.asarray(pulses, dtype=np.float64)
    # no pulse is read as neutral, whose thrust is exactly 0 N
    return np.asarray(t200.thrust_from_pwm(np.where(p >= MIN_VALID_PULSE_US, p,
                                                    float(NEUTRAL_US)), voltage))


def pulse_direction(pulses: ArrayLike) -> IntArray:
    """Direction each pulse width (us) turns a thruster: +1 above the dead band, -1 below
    it, 0 inside it (stopped)."""
    p = np.asarray(pulses, dtype=np.float64)
    out = np.empty(p.shape, dtype=np.int64)
    _directions(p.reshape(-1), out.reshape(-1))
    return out


@numba.njit(cache=True)
def _directions(pulses: FloatArray, out: IntArray) -> None:  # pragma: no cover - compiled
    """``pulse_direction`` of each element (one call a period: no numpy temporaries)."""
    for i in range(pulses.size):
        u = pulses[i] - NEUTRAL_US
        out[i] = 1 if u > DEAD_BAND_US else (-1 if u < -DEAD_BAND_US else 0)
