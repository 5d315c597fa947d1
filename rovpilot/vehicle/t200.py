"""Blue Robotics T200 thruster through a Basic ESC: PWM <-> thrust <-> current.

Thrust model (per direction, per supply voltage)::

    F = a x + b x^2,   x = max(|pwm - 1500| - d, 0)   (pwm in us, F in N)

with separate forward (pwm > 1500, F > 0) and reverse (pwm < 1500, F < 0) coefficients.
Current model (per direction, per voltage): I = c |F|^p (A per thruster); the data show
no idle current (0 A at 1500 us). PWM spans 1100 ... 1900 us, 1500 us is stop.

The coefficients are fitted to Blue Robotics' published performance table (10-20 V,
September 2019, shipped as ``rovpilot/vehicle/data/t200_performance_10-20V.csv``) by
``fit_from_csv``; the result is stored below in ``T200_TABLE`` so nothing is computed at
import time, and the unit tests re-run the fit to prove the table is what the data give.
Between the tabulated voltages every coefficient is interpolated linearly (clamped at
10 V and 20 V), so a sagging battery changes the curve smoothly.

Fit: for each voltage and direction, the thrust curve is a least-squares fit constrained to
pass through the full-throttle point (so ``thrust_limits`` equals the measured thrust at
1900 / 1100 us, e.g. 51.44 N / 39.91 N at 16 V), with the effective dead band ``d`` found
by a 1-D search (grid, then Brent). Without that constraint the same machinery returns the
spec's coefficients (16 V forward a = 0.0787, b = 1.83e-4, d = 34.8) but overshoots full
throttle by 1.7 N. The current curve is an unconstrained least-squares fit of I against the
measured thrust.
"""

from __future__ import annotations

import functools
import itertools
import math
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rovpilot.typedefs import FloatArray

PWM_STOP_US = 1500.0
PWM_MIN_US = 1100.0
PWM_MAX_US = 1900.0
PWM_SPAN_US = PWM_MAX_US - PWM_STOP_US  # 400 us of travel each way

DATA_FILE = "t200_performance_10-20V.csv"

# Fitted by fit_from_csv(default_data_path()); regenerate with
#   python -c "from rovpilot.vehicle import t200; t200.print_table()"
# Columns: voltage (V);
#   forward  d (us), a (N/us), b (N/us^2);  reverse  d, a, b   (thrust magnitudes);
#   current  c_fwd (A/N^p), p_fwd, c_rev, p_rev.
TABLE_COLUMNS = ("voltage", "d_fwd", "a_fwd", "b_fwd", "d_rev", "a_rev", "b_rev",
                 "c_fwd", "p_fwd", "c_rev", "p_rev")
T200_TABLE: tuple[tuple[float, ...], ...] = (
    (10, 53.94856, 0.0596546, 6.72011e-05, 52.83373, 0.04700226, 5.253044e-05,
     0.07815528, 1.535804, 0.1005403, 1.572074),
    (12, 48.56057, 0.07078994, 9.347547e-05, 48.80024, 0.05783464, 6.619428e-05,
     0.06889676, 1.529352, 0.08152336, 1.595025),
    (14, 45.31278, 0.08323469, 0.0001179727, 45.96965, 0.06883908, 8.072108e-05,
     0.05851153, 1.538975, 0.0666735, 1.616867),
    (16, 42.84187, 0.09527311, 0.000136472, 44.49195, 0.07904153, 9.342808e-05,
     0.04740589, 1.573863, 0.05315796, 1.654074),
    (18, 31.70508, 0.07321763, 0.0002361564, 38.1232, 0.07527551, 0.000135738,
     0.05596174, 1.51644, 0.05264107, 1.643151),
    (20, 16.63619, 0.04200109, 0.0003389919, 26.85132, 0.0548257, 0.0002077311,
     0.07879735, 1.422717, 0.07225008, 1.556244),
)


class T200Fit(NamedTuple):
    """One voltage's fitted coefficients plus the fit's residuals (N, A)."""

    row: tuple[float, ...]
    thrust_max_error_n: tuple[float, float]  # (forward, reverse) max |model - data|
    thrust_rms_error_n: tuple[float, float]
    current_max_error_a: tuple[float, float]
    current_rms_error_a: tuple[float, float]


def default_data_path() -> Traversable:
    """The packaged copy of Blue Robotics' T200 table (an importlib.resources file)."""
    return resources.files("rovpilot.vehicle") / "data" / DATA_FILE


def read_table(path: str | Path | Traversable | None = None) -> dict[str, FloatArray]:
    """Read the performance CSV into columns (voltage_v, pwm_us, current_a, force_n, ...)."""
    source = default_data_path() if path is None else path
    if isinstance(source, str):
        source = Path(source)
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{source}: cannot read the T200 table ({exc})") from exc
    lines = [ln for ln in text.splitlines() if ln.strip()]
    header = [h.strip() for h in lines[0].split(",")]
    required = {"voltage_v", "pwm_us", "current_a", "force_n"}
    missing = required - set(header)
    if missing:
        raise ValueError(f"{source}: missing column(s) {', '.join(sorted(missing))}")
    try:
        values = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    except ValueError as exc:
        raise ValueError(f"{source}: non-numeric value ({exc})") from exc
    if values.ndim != 2 or values.shape[1] != len(header):
        raise ValueError(f"{source}: every row must have {len(header)} fields")
    return {name: values[:, i] for i, name in enumerate(header)}


def _constrained_quadratic(u: FloatArray, force: FloatArray, d: float) -> tuple[float, float,
                                                                                 float]:
    """(a, b, sse) of F = a x + b x^2 through the full-throttle point, for dead band d."""
    i_end = int(np.argmax(u))
    x_end = u[i_end] - d
    f_end = force[i_end]
    x = np.maximum(u - d, 0.0)
    # a = (f_end - b x_end^2) / x_end  =>  F = f_end x / x_end + b (x^2 - x x_end)
    g = x * x - x * x_end
    r0 = force - f_end * x / x_end
    b = float(g @ r0 / (g @ g))
    a = float((f_end - b * x_end * x_end) / x_end)
    res = a * x + b * x * x - force
    return a, b, float(res @ res)


def _fit_thrust(u: FloatArray, force: FloatArray) -> tuple[float, float, float]:
    """(d, a, b) for one direction: grid search on d (0.1 us) refined by bounded Brent."""
    from scipy.optimize import minimize_scalar

    grid = np.arange(0.0, 60.0 + 1e-9, 0.1)
    sse = np.array([_constrained_quadratic(u, force, d)[2] for d in grid])
    k = int(np.argmin(sse))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    best = minimize_scalar(lambda d: _constrained_quadratic(u, force, d)[2], bounds=(lo, hi),
                           method="bounded", options={"xatol": 1e-8})
    d = float(best.x)
    a, b, _ = _constrained_quadratic(u, force, d)
    return d, a, b


def _fit_current(force: FloatArray, current: FloatArray) -> tuple[float, float]:
    """(c, p) of I = c F^p by least squares on I, started from the log-log line."""
    from scipy.optimize import least_squares

    keep = (force > 0.0) & (current > 0.0)
    f, i = force[keep], current[keep]
    p0, logc0 = np.polyfit(np.log(f), np.log(i), 1)
    sol = least_squares(lambda q: q[0] * f ** q[1] - i, x0=[np.exp(logc0), p0],
                        method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return float(sol.x[0]), float(sol.x[1])


def fit_from_csv(path: str | Path | Traversable | None = None) -> list[T200Fit]:
    """Fit the thrust and current models at every voltage in the CSV (default: packaged).

    Returns one ``T200Fit`` per voltage, ascending; ``row`` has the ``TABLE_COLUMNS`` layout.
    """
    cols = read_table(path)
    fits: list[T200Fit] = []
    for volt in np.unique(cols["voltage_v"]):
        at = cols["voltage_v"] == volt
        pwm, force, current = cols["pwm_us"][at], cols["force_n"][at], cols["current_a"][at]
        thrust_coef: list[float] = []
        current_coef: list[float] = []
        t_max, t_rms, i_max, i_rms = [], [], [], []
        for sign in (1.0, -1.0):
            side = sign * (pwm - PWM_STOP_US) > 0.0
            u = np.abs(pwm[side] - PWM_STOP_US)
            mag = np.abs(force[side])
            d, a, b = _fit_thrust(u, mag)
            if a <= 0.0 or b <= 0.0:
                raise ValueError(f"T200 fit at {volt:g} V gave a non-monotone curve "
                                 f"(a={a:g}, b={b:g})")
            x = np.maximum(u - d, 0.0)
            res = a * x + b * x * x - mag
            c, p = _fit_current(mag, current[side])
            nz = mag > 0.0
            ires = c * mag[nz] ** p - current[side][nz]
            thrust_coef += [d, a, b]
            current_coef += [c, p]
            t_max.append(float(np.abs(res).max()))
            t_rms.append(float(np.sqrt(np.mean(res * res))))
            i_max.append(float(np.abs(ires).max()))
            i_rms.append(float(np.sqrt(np.mean(ires * ires))))
        fits.append(T200Fit((float(volt), *thrust_coef, *current_coef),
                            (t_max[0], t_max[1]), (t_rms[0], t_rms[1]),
                            (i_max[0], i_max[1]), (i_rms[0], i_rms[1])))
    return fits


def print_table(path: str | Path | Traversable | None = None) -> None:
    """Print the fitted table as the Python literal stored in ``T200_TABLE``."""
    for fit in fit_from_csv(path):
        row = [f"{v:.7g}" for v in fit.row]
        print(f"    ({', '.join(row[:7])},\n     {', '.join(row[7:])}),")


# --- the model ----------------------------------------------------------------------------

@functools.cache
def _table() -> FloatArray:
    """``T200_TABLE`` as a read-only array (built on first use, not at import)."""
    table = np.asarray(T200_TABLE, dtype=np.float64)
    table.setflags(write=False)
    return table


def _coefficients(voltage: FloatArray) -> FloatArray:
    """Every ``TABLE_COLUMNS`` entry at ``voltage`` (shape voltage.shape + (11,)),
    linear in voltage between the tabulated ones, clamped at the table ends."""
    if voltage.ndim == 0:
        return _row_array(float(voltage))
    table = _table()
    vt = table[:, 0]
    v = np.clip(voltage, vt[0], vt[-1])
    i = np.clip(np.searchsorted(vt, v, side="right") - 1, 0, len(vt) - 2)
    w = ((v - vt[i]) / (vt[i + 1] - vt[i]))[..., None]
    return table[i] * (1.0 - w) + table[i + 1] * w


@functools.lru_cache(maxsize=256)
def _row_array(voltage: float) -> FloatArray:
    """``_row_at(voltage)`` as a read-only array, kept per voltage: a loop calls the curves
    at one supply voltage many times a period (the voltage moves a few times a dive)."""
    row = np.array(_row_at(voltage))
    row.setflags(write=False)
    return row


@functools.lru_cache(maxsize=256)
def _row_at(voltage: float) -> tuple[float, ...]:
    """``_coefficients`` for one voltage in plain Python (the common, scalar case)."""
    rows = T200_TABLE
    if voltage <= rows[0][0]:
        return rows[0]
    for lo, hi in itertools.pairwise(rows):
        if voltage <= hi[0]:
            w = (voltage - lo[0]) / (hi[0] - lo[0])
            return tuple((1.0 - w) * x + w * y for x, y in zip(lo, hi, strict=True))
    return rows[-1]


@functools.cache
def _columns(name: str) -> tuple[int, int]:
    """Table columns of coefficient ``name``'s forward and reverse curves."""
    return TABLE_COLUMNS.index(f"{name}_fwd"), TABLE_COLUMNS.index(f"{name}_rev")


def _by_direction(coef: FloatArray, forward: NDArray[np.bool_], name: str) -> FloatArray:
    """Coefficient ``name`` ("d", "a", "b", "c", "p") of the forward or reverse curve."""
    j_fwd, j_rev = _columns(name)
    return np.where(forward, coef[..., j_fwd], coef[..., j_rev])


def _finite(value: ArrayLike, what: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"T200: {what} must be finite, got {value!r}")
    return arr


def _out(arr: FloatArray) -> FloatArray | float:
    return float(arr) if arr.ndim == 0 else arr


@numba.njit(cache=True)
def _thrust_one(pwm: float, c: FloatArray) -> float:  # pragma: no cover - compiled
    """F = sign(u) (a x + b x^2), x = max(|u| - d, 0), u = pwm - 1500 (pwm clamped to
    1100..1900); ``c`` = (d, a, b) forward then reverse."""
    u = min(max(pwm, PWM_MIN_US), PWM_MAX_US) - PWM_STOP_US
    if u > 0.0:
        x = max(abs(u) - c[0], 0.0)
        return float(c[1] * x + c[2] * x * x)
    if u < 0.0:
        x = max(abs(u) - c[3], 0.0)
        return float(-(c[4] * x + c[5] * x * x))
    return 0.0


@numba.njit(cache=True)
def _pwm_one(force: float, c: FloatArray) -> float:  # pragma: no cover - compiled
    """The inverse of ``_thrust_one`` (see ``pwm_from_thrust``)."""
    j = 0 if force > 0.0 else 3
    d, a, b = c[j], c[j + 1], c[j + 2]
    mag = abs(force)
    if mag < a + b:
        return PWM_STOP_US
    sign = 1.0 if force > 0.0 else -1.0
    # x = (-a + sqrt(a^2 + 4 b F)) / (2 b), written without cancellation
    x = 2.0 * mag / (a + math.sqrt(a * a + 4.0 * b * mag))
    return PWM_STOP_US + sign * min(d + x, PWM_SPAN_US)


@numba.njit(cache=True)
def _curve_each(inverse: bool, x: FloatArray, coef: FloatArray,
                out: FloatArray) -> bool:  # pragma: no cover - compiled
    """``out[i]`` = the curve (``_pwm_one`` if ``inverse`` else ``_thrust_one``) of ``x[i]``
    with the coefficients ``coef[i]`` (or ``coef[0]`` for all); False if some x is not
    finite."""
    one = coef.shape[0] == 1
    for i in range(x.size):
        v = x[i]
        if not math.isfinite(v):
            return False
        c = coef[0] if one else coef[i]
        out[i] = _pwm_one(v, c) if inverse else _thrust_one(v, c)
    return True


@functools.lru_cache(maxsize=256)
def _curve_row(voltage: float) -> FloatArray:
    """(d, a, b) forward then reverse at one voltage, shape (1, 6), read-only."""
    row = np.array([_row_at(voltage)[1:7]])
    row.setflags(write=False)
    return row


def _curve(inverse: bool, values: ArrayLike, voltage: ArrayLike,
           what: str) -> FloatArray | float:
    """``thrust_from_pwm`` (``inverse`` False) or ``pwm_from_thrust`` of ``values``."""
    x = np.asarray(values, dtype=np.float64)
    if type(voltage) is float or np.ndim(voltage) == 0:
        v = float(voltage)  # type: ignore[arg-type]
        if not math.isfinite(v):
            raise ValueError(f"T200: voltage must be finite, got {voltage!r}")
        shape, coef = x.shape, _curve_row(v)
        flat = x.reshape(-1)
    else:
        volt = _finite(voltage, "voltage")
        shape = np.broadcast_shapes(x.shape, volt.shape)
        coef = np.broadcast_to(_coefficients(volt)[..., 1:7], (*shape, 6)).reshape(-1, 6)
        flat = np.broadcast_to(x, shape).reshape(-1)
    out = np.empty(flat.size)
    if not _curve_each(inverse, np.ascontiguousarray(flat), np.ascontiguousarray(coef), out):
        raise ValueError(f"T200: {what} must be finite, got {values!r}")
    return _out(out.reshape(shape))


def thrust_from_pwm(pwm_us: ArrayLike, voltage: ArrayLike) -> FloatArray | float:
    """Thrust (N, + = forward) of a T200 at PWM ``pwm_us`` (us, clamped to 1100..1900)
    and supply ``voltage`` (V). Broadcasts over arrays; scalars give a float."""
    return _curve(False, pwm_us, voltage, "pwm_us")


def pwm_from_thrust(thrust_n: ArrayLike, voltage: ArrayLike) -> FloatArray | float:
    """PWM (us, 1100..1900) that makes thrust ``thrust_n`` (N, + = forward) at ``voltage``.

    Closed-form inverse of the quadratic. Thrust smaller in magnitude than what one
    microsecond beyond the dead band gives (a + b) maps to 1500 us (stop); thrust beyond the
    limits maps to 1100 / 1900 us.
    """
    return _curve(True, thrust_n, voltage, "thrust_n")


def thrust_limits(voltage: float) -> tuple[float, float]:
    """(max forward, max reverse) thrust magnitudes (N, both > 0) at full PWM travel."""
    coef = _coefficients(np.asarray(float(_finite(voltage, "voltage"))))
    limits = []
    for side in ("fwd", "rev"):
        d, a, b = (coef[TABLE_COLUMNS.index(f"{name}_{side}")] for name in ("d", "a", "b"))
        x = PWM_SPAN_US - d
        limits.append(float(a * x + b * x * x))
    return limits[0], limits[1]


def stop_thrust(voltage: float) -> tuple[float, float]:
    """(forward, reverse) thrust magnitudes (N, > 0) below which ``pwm_from_thrust``
    commands stop (1500 us): a + b, what one microsecond beyond the dead band gives."""
    return _stop_thrust(float(voltage))


@functools.lru_cache(maxsize=256)  # per supply voltage: a loop asks every period
def _stop_thrust(voltage: float) -> tuple[float, float]:
    coef = _coefficients(np.asarray(float(_finite(voltage, "voltage"))))
    return tuple(float(coef[TABLE_COLUMNS.index(f"a_{side}")]  # type: ignore[return-value]
                       + coef[TABLE_COLUMNS.index(f"b_{side}")]) for side in ("fwd", "rev"))


def current_coefficients(voltage: float) -> tuple[float, float, float, float]:
    """(c_fwd, p_fwd, c_rev, p_rev) at ``voltage``: one thruster draws I = c |F|^p (A, F in N)."""
    return _current_coefficients(float(voltage))


@functools.lru_cache(maxsize=256)  # per supply voltage: a loop asks every period
def _current_coefficients(voltage: float) -> tuple[float, float, float, float]:
    coef = _coefficients(np.asarray(float(_finite(voltage, "voltage"))))
    c_fwd, p_fwd, c_rev, p_rev = (float(coef[TABLE_COLUMNS.index(name)])
                                  for name in ("c_fwd", "p_fwd", "c_rev", "p_rev"))
    return c_fwd, p_fwd, c_rev, p_rev


def current_from_thrust(thrust_n: ArrayLike, voltage: ArrayLike) -> FloatArray | float:
    """Current (A) one T200 draws to make thrust ``thrust_n`` (N, + = forward) at ``voltage``.

    Not clipped at the thrust limits: callers that need the limits apply them first.
    """
    force = _finite(thrust_n, "thrust_n")
    volt = _finite(voltage, "voltage")
    coef = _coefficients(volt)
    fwd = force >= 0.0
    c, p = (_by_direction(coef, fwd, name) for name in ("c", "p"))
    return _out(c * np.abs(force) ** p)
