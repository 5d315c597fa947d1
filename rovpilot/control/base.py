"""The controller interface and the machinery every compiled controller shares.

A controller maps (t, estimate, reference) to the body-frame generalized force tau
(6,: N, N m). It keeps its own adaptive/integral states, integrates them with the time
step it sees between calls (explicit Euler, after computing tau from the states at t),
freezes them while the allocator reports saturated thrusters (``notify_saturation``),
and refuses poses and references near pitch +-90 deg where the Euler kinematics are
singular. No clocks, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Protocol, cast, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from rovpilot.control.terms import pack_model
from rovpilot.exceptions import RovpilotError
from rovpilot.typedefs import FloatArray, Reference, StateEstimate
from rovpilot.vehicle.model import VehicleModel

#: Default refusal margin: poses or references with |theta| above this are refused (deg).
DEFAULT_PITCH_LIMIT_DEG = 80.0


class PitchSingularityError(RovpilotError, ValueError):
    """A reference or estimate comes too close to pitch +-90 deg (Euler singularity)."""


class EstimatePitchError(PitchSingularityError):
    """The estimated pose is beyond the pitch limit (the vehicle has tipped over, or the
    estimate diverged); a simulation treats this as a diverged run."""


@runtime_checkable
class Controller(Protocol):
    """What every controller offers (see the module docstring)."""

    @property
    def name(self) -> str:
        """The controller's name (mdsmac, pid, ...)."""
        ...

    def reset(self) -> None:
        """Forget all internal states (adaptive gains, integrators, last time)."""

    def step(self, t: float, estimate: StateEstimate, reference: Reference) -> FloatArray:
        """Body-frame demand tau (6,: N, N m) at vehicle time ``t`` (s)."""
        ...

    def internal_state(self) -> dict[str, float | list[float]]:
        """Inspectable states for logging (floats and lists of floats only)."""
        ...

    def notify_saturation(self, flags: ArrayLike | bool) -> None:
        """Allocation feedback: True (any) while thrusters saturate - freezes adaptation."""


class KernelController:
    """Base of the compiled controllers: gains as rows of a (n_gains, 6) array ``G``,
    states and diagnostics as rows of ``S``; subclasses name the rows and give the kernel.

    ``gains``: mapping gain name -> (6,) per-DOF values (see ``rovpilot.control.gains``).
    """

    name: ClassVar[str] = ""
    GAIN_NAMES: ClassVar[tuple[str, ...]] = ()
    STATE_NAMES: ClassVar[tuple[str, ...]] = ()
    DIAG_NAMES: ClassVar[tuple[str, ...]] = ()

    def __init__(self, model: VehicleModel, gains: Mapping[str, ArrayLike], *,
                 pitch_limit_deg: float = DEFAULT_PITCH_LIMIT_DEG) -> None:
        missing = [g for g in self.GAIN_NAMES if g not in gains]
        if missing:
            raise ValueError(f"{self.name}: missing gains {', '.join(missing)}")
        unknown = sorted(set(gains) - set(self.GAIN_NAMES))
        if unknown:
            raise ValueError(f"{self.name}: unknown gains {', '.join(unknown)}")
        if not 0.0 < pitch_limit_deg < 90.0:
            raise ValueError(f"pitch_limit_deg must be in (0, 90), got {pitch_limit_deg}")
        self.model = model
        self.gains = {k: np.array(gains[k], dtype=float).reshape(6) for k in self.GAIN_NAMES}
        self._P = pack_model(model)
        self._G = self._gain_rows()
        self._S = np.zeros((len(self.STATE_NAMES) + len(self.DIAG_NAMES), 6))
        self._tau = np.zeros(6)
        self._pitch_limit = math.radians(pitch_limit_deg)
        self._t_prev: float | None = None
        self._frozen = False
        self._kernel = self.kernel()
        self.reset()

    # --- subclass hooks ---------------------------------------------------------------
    def kernel(self) -> Callable[..., None]:  # pragma: no cover - abstract
        """The compiled step: kernel(P, G, S, eta, nu, eta_d, eta_d_dot, eta_d_ddot, dt,
        frozen, tau)."""
        raise NotImplementedError

    def _gain_rows(self) -> FloatArray:
        """Gain rows for the kernel (default: the gains in GAIN_NAMES order)."""
        return np.vstack([self.gains[k] for k in self.GAIN_NAMES])

    def _initial_state(self, S: FloatArray) -> None:
        """Set the initial states in S (already zeroed)."""

    # --- Controller interface ---------------------------------------------------------
    def reset(self) -> None:
        """Forget all internal states (see ``Controller.reset``)."""
        self._S[:] = 0.0
        self._initial_state(self._S)
        self._t_prev = None
        self._frozen = False

    def step(self, t: float, estimate: StateEstimate, reference: Reference) -> FloatArray:
        """Body-frame tau (6,) at time ``t`` (s); see ``Controller.step``."""
        if not estimate.valid:
            self._t_prev = None  # restart integration when the estimate comes back
            return np.zeros(6)
        eta_d = reference.eta
        if abs(eta_d[4]) > self._pitch_limit:
            raise PitchSingularityError(
                f"{self.name}: reference pitch {math.degrees(eta_d[4]):.1f} deg is beyond "
                f"+-{math.degrees(self._pitch_limit):.0f} deg; the Euler-angle kinematics "
                "are singular at +-90 deg, so this controller refuses it"
            )
        eta = estimate.eta
        if abs(eta[4]) > self._pitch_limit:
            raise EstimatePitchError(
                f"{self.name}: estimated pitch {math.degrees(eta[4]):.1f} deg is beyond "
                f"+-{math.degrees(self._pitch_limit):.0f} deg (Euler singularity at +-90)"
            )
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        if dt < 0.0:
            raise ValueError(f"{self.name}: time went backwards ({self._t_prev} -> {t} s)")
        self._t_prev = t
        self._kernel(self._P, self._G, self._S, eta, estimate.nu, eta_d, reference.eta_dot,
                     reference.eta_ddot, dt, self._frozen, self._tau)
        return self._tau.copy()

    def internal_state(self) -> dict[str, float | list[float]]:
        """Adaptive states and diagnostics by name, per DOF (see ``Controller``)."""
        out: dict[str, float | list[float]] = {}
        rows = self._S.tolist()  # Python floats, the values float() gives, in one call
        for i, key in enumerate(self.STATE_NAMES + self.DIAG_NAMES):
            out[key] = rows[i]
        out["frozen"] = float(self._frozen)
        return out

    def notify_saturation(self, flags: ArrayLike | bool) -> None:
        """Freeze adaptation on the next steps while any flag is set."""
        self._frozen = bool(np.any(flags))

    def state_row(self, key: str) -> FloatArray:
        """A copy of one named state or diagnostic row (6,)."""
        return cast(FloatArray, self._S[(self.STATE_NAMES + self.DIAG_NAMES).index(key)].copy())

    def set_state(self, values: Mapping[str, Sequence[float]]) -> None:
        """Overwrite named states (for tests and warm starts)."""
        names = self.STATE_NAMES + self.DIAG_NAMES
        for key, row in values.items():
            self._S[names.index(key)] = np.asarray(row, dtype=float)

    def describe(self) -> dict[str, Any]:
        """Name and gains, for logs and reports."""
        return {"controller": self.name,
                "gains": {k: [float(x) for x in v] for k, v in self.gains.items()}}
