"""Thrust allocation: generalized force tau (6, body frame, N and N m) to n thrusts (N).

Method:
1. Weighted pseudo-inverse f0 = W^-1 B^T (B W^-1 B^T)^-1 tau (precomputed matrix): the
   allocation with the least weighted effort sum w_i f_i^2. Inside the limits: done.
2. Otherwise move inside the null space of B (n - 6 dimensions; 2 for eight thrusters):
   f = f0 + N z changes no component of tau. Among the z that bring every thruster inside
   [-f_max_rev, f_max_fwd], take the one of least weighted effort (N is W-orthonormal, so
   that is the least |z|): an exact projection of the origin onto a small polygon, found by
   enumerating the candidate active sets (precomputed linear maps).
3. If no z does it, the demand is infeasible. Plain (``attitude_first`` False, the
   class's default): tau is scaled along its own direction to the largest feasible
   multiple s tau, s in [0, 1), by solving the small linear programme max s subject to
   -f_max_rev <= s f0 + N z <= f_max_fwd exactly (vertex enumeration in n - 5 unknowns).
   Attitude first (the flight stack's default: ``pilot.stack.build_stack``): the moments
   (K, M, N) are kept whole and each force axis (X, Y, Z) is scaled on its own,
   tau = (k_X X, k_Y Y, k_Z Z, K, M, N) with every k_i in [0, 1]: first the fraction c_i
   each axis could have alone with the moments, then the largest common share s of those
   (k_i = s c_i), then each axis in turn (X, Y, Z, twice) as far as it still goes with the
   others as they are: a short sequence of 1-D line searches (the same vertex enumeration,
   from the present allocation). So a heave demand beyond the vertical thrusters no longer
   takes surge and sway down with it. Only when the moments alone do not fit are they
   scaled along their own direction, with no force. ``scale`` is then the smallest k_i (in
   that last case, the moments' factor).
The enumerations run in compiled loops (numba) on work space allocated once per allocator,
so an allocator is not to be shared between threads.
The thrusters at a limit are flagged; the controller uses that for anti-windup. The
supply-current limit comes right after, in ``rovpilot.pilot.step.ControlStep``, at the
present supply voltage: when it scales the thrusts down, every thruster is flagged too.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rovpilot.typedefs import FloatArray
from rovpilot.vehicle.geometry import thrust_matrix

if TYPE_CHECKING:
    from rovpilot.vehicle.params import VehicleParams

BoolArray = NDArray[np.bool_]

_REL_TOL = 1e-9  # relative tolerance on the thrust limits in the feasibility tests
_FLAG_REL_TOL = 1e-6  # a thruster within this fraction of full thrust of a limit is 'at' it
_MAX_CANDIDATES = 20000  # guard against enumerating huge null spaces (many thrusters)
_PASSES = 2  # attitude first: passes of raising each force axis alone as far as it goes
_RISE_MIN = 1e-9  # attitude first: a pass that raises no axis by more ends the passes


@numba.njit(cache=True)
def _null_move_kernel(proj: FloatArray, G: FloatArray, f0: FloatArray, lo: FloatArray,
                      hi: FloatArray, tol: float, h: FloatArray, zc: FloatArray,
                      z_out: FloatArray) -> bool:
    """Least-|z| of the candidate moves z_c = proj[c] h, h = [hi - f0; f0 - lo], that keep
    G z <= h (to ``tol``), into ``z_out``; False when none does. ``h``, ``zc``: work space
    (2n, k)."""
    n = f0.shape[0]
    k = G.shape[1]
    for i in range(n):
        h[i] = hi[i] - f0[i]
        h[n + i] = f0[i] - lo[i]
    best = np.inf
    for c in range(proj.shape[0]):
        for j in range(k):
            acc = 0.0
            for r in range(2 * n):
                acc += proj[c, j, r] * h[r]
            zc[j] = acc
        ok = True
        for r in range(2 * n):
            g = 0.0
            for j in range(k):
                g += G[r, j] * zc[j]
            if g - h[r] > tol:
                ok = False
                break
        if ok:
            norm = 0.0
            for j in range(k):
                norm += zc[j] * zc[j]
            if norm < best:
                best = norm
                for j in range(k):
                    z_out[j] = zc[j]
    return best < np.inf


@numba.njit(cache=True)
def _vertex_kernel(a: FloatArray, d: FloatArray, thr: NDArray[np.intp], sgn: FloatArray,
                   q: FloatArray, b: FloatArray, num0: FloatArray, mpinv: FloatArray,
                   N: FloatArray, lo: FloatArray, hi: FloatArray, tol: float,
                   s_buf: FloatArray, z_buf: FloatArray, ok_buf: NDArray[np.bool_],
                   rhs: FloatArray, z: FloatArray, z_out: FloatArray) -> float:
    """max s with lo <= a + s d + N z <= hi over the candidate vertices (``_prepare_lp``),
    ties in s broken by the least |z| (into ``z_out``); -1 when no vertex is feasible.
    ``s_buf``, ``z_buf``, ``ok_buf`` (one row per candidate), ``rhs`` (k + 1), ``z`` (k):
    work space."""
    m, kk = thr.shape
    k = kk - 1
    n = a.shape[0]
    num_max = 0.0
    for c in range(m):  # numerators and denominators of Cramer's rule for s
        num = num0[c]
        den = 0.0
        for j in range(kk):
            t = thr[c, j]
            num -= sgn[c, j] * a[t] * q[c, j]
            den += sgn[c, j] * d[t] * q[c, j]
        s_buf[c] = num
        z_buf[c, 0] = den if k > 0 else 0.0
        ok_buf[c] = True
        if k == 0:
            s_buf[c] = num / den if den != 0.0 else np.nan
        num_max = max(num_max, abs(num))
    threshold = 1e-12 * max(num_max, tol)
    best = -np.inf
    for c in range(m):
        if k > 0:
            num, den = s_buf[c], z_buf[c, 0]
            if abs(den) <= threshold:
                ok_buf[c] = False
                continue
            s = num / den
        else:
            s = s_buf[c]
            if not np.isfinite(s):
                ok_buf[c] = False
                continue
        if s < -1e-12 or s < best - 1e-12:  # cannot be (near) the largest: not checked
            ok_buf[c] = False
            continue
        for j in range(kk):
            t = thr[c, j]
            rhs[j] = b[c, j] - sgn[c, j] * (a[t] + s * d[t])
        for j in range(k):
            acc = 0.0
            for r in range(kk):
                acc += mpinv[c, j, r] * rhs[r]
            z[j] = acc
        ok = True
        for i in range(n):
            f = a[i] + s * d[i]
            for j in range(k):
                f += N[i, j] * z[j]
            if f - hi[i] > tol or lo[i] - f > tol:
                ok = False
                break
        ok_buf[c] = ok
        if ok:
            s_buf[c] = s
            for j in range(k):
                z_buf[c, j] = z[j]
            best = max(best, s)
    if best == -np.inf:
        return -1.0
    least = np.inf
    for c in range(m):
        if ok_buf[c] and s_buf[c] >= best - 1e-12:
            norm = 0.0
            for j in range(k):
                norm += z_buf[c, j] * z_buf[c, j]
            if norm < least:
                least = norm
                for j in range(k):
                    z_out[j] = z_buf[c, j]
    return best


@numba.njit(cache=True)
def _step_kernel(a: FloatArray, d: FloatArray, proj: FloatArray, G: FloatArray,
                 thr: NDArray[np.intp], sgn: FloatArray, q: FloatArray, b: FloatArray,
                 num0: FloatArray, mpinv: FloatArray, N: FloatArray, lo: FloatArray,
                 hi: FloatArray, tol: float, work: FloatArray, h: FloatArray, zc: FloatArray,
                 s_buf: FloatArray, z_buf: FloatArray, ok_buf: NDArray[np.bool_],
                 rhs: FloatArray, z: FloatArray, z_out: FloatArray) -> float:
    """max s in [0, 1] with lo <= a + s d + N z <= hi for some z (``a`` fits): 1 when the
    null-space projection fits a + d (the cheap test), else the vertex enumeration."""
    for i in range(a.shape[0]):
        work[i] = a[i] + d[i]
    if proj.shape[0] > 0 and _null_move_kernel(proj, G, work, lo, hi, tol, h, zc, z_out):
        return 1.0
    s = _vertex_kernel(a, d, thr, sgn, q, b, num0, mpinv, N, lo, hi, tol, s_buf, z_buf,
                       ok_buf, rhs, z, z_out)
    return min(max(s, 0.0), 1.0)


@numba.njit(cache=True)
def _prioritised_kernel(fm: FloatArray, cols: FloatArray, want: NDArray[np.bool_],
                        passes: int, rise_min: float, proj: FloatArray, G: FloatArray,
                        work: FloatArray, h: FloatArray, zc: FloatArray,
                        thr: NDArray[np.intp], sgn: FloatArray,
                        q: FloatArray, b: FloatArray, num0: FloatArray, mpinv: FloatArray,
                        N: FloatArray, lo: FloatArray, hi: FloatArray, tol: float,
                        s_buf: FloatArray, z_buf: FloatArray, ok_buf: NDArray[np.bool_],
                        rhs: FloatArray, z: FloatArray, z_out: FloatArray, base: FloatArray,
                        d: FloatArray, k_out: FloatArray) -> None:
    """The force fractions k (into ``k_out``, 3) of ``Allocator._prioritised`` for the
    moments' thrusts ``fm`` (n, fitting) and the force axes' full demands ``cols``
    (n x 3): each axis alone, the common share of those, then ``passes`` rounds of each
    axis alone as far as it goes (1-D line searches by ``_vertex_kernel``).
    ``base``, ``d`` (n): work space."""
    n = fm.shape[0]
    alone = np.zeros(3)
    for i in range(3):
        if want[i]:
            for r in range(n):
                d[r] = cols[r, i]
            alone[i] = _step_kernel(fm, d, proj, G, thr, sgn, q, b, num0, mpinv, N, lo, hi,
                                    tol, work, h, zc, s_buf, z_buf, ok_buf, rhs, z, z_out)
    for r in range(n):
        d[r] = cols[r, 0] * alone[0] + cols[r, 1] * alone[1] + cols[r, 2] * alone[2]
    step = _step_kernel(fm, d, proj, G, thr, sgn, q, b, num0, mpinv, N, lo, hi, tol, work,
                        h, zc, s_buf, z_buf, ok_buf, rhs, z, z_out)
    for i in range(3):
        k_out[i] = step * alone[i]
    for r in range(n):
        base[r] = fm[r] + step * d[r]
    for _ in range(passes):
        moved = False
        for i in range(3):
            if not want[i] or k_out[i] >= 1.0:
                continue
            gap = 1.0 - k_out[i]
            for r in range(n):
                d[r] = cols[r, i] * gap
            step = _step_kernel(base, d, proj, G, thr, sgn, q, b, num0, mpinv, N, lo, hi,
                                tol, work, h, zc, s_buf, z_buf, ok_buf, rhs, z, z_out)
            if step > 0.0:
                k_out[i] += step * gap
                for r in range(n):
                    base[r] += step * d[r]
                moved = moved or step > rise_min
        if not moved:
            break
    for i in range(3):
        k_out[i] = min(k_out[i], 1.0)


class AllocationResult(NamedTuple):
    """Thrusts (N, one per thruster), which are at a limit, the tau they really produce
    (6, body frame) and the factor the demand was scaled by (1.0 = fully achieved)."""

    thrust: FloatArray
    saturated: BoolArray
    tau_achieved: FloatArray
    scale: float


def _limits(value: ArrayLike, n: int, name: str) -> FloatArray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
    except ValueError as exc:
        raise ValueError(f"Allocator: {name} must be a number or {n} numbers, "
                         f"got {value!r}") from exc
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"Allocator: {name} must be finite and > 0 for every thruster, "
                         f"got {value!r}")
    arr.setflags(write=False)
    return arr


class Allocator:
    """Maps tau (6,) to thrusts (n,) within asymmetric limits, keeping tau's direction, or
    with ``attitude_first`` the moments whole and each force axis scaled on its own.

    ``model_or_B``: a 6 x n thrust configuration matrix (tau = B f) or anything with a
    ``.B`` attribute (``VehicleModel``). ``f_max_fwd`` / ``f_max_rev``: forward and reverse
    thrust magnitudes (N, > 0), scalars or one per thruster. ``weights``: positive effort
    weights w_i (default 1); a larger weight makes a thruster work less.
    """

    def __init__(self, model_or_B: ArrayLike | object, f_max_fwd: ArrayLike,
                 f_max_rev: ArrayLike, weights: ArrayLike | None = None, *,
                 attitude_first: bool = False) -> None:
        self.attitude_first = bool(attitude_first)
        raw = getattr(model_or_B, "B", model_or_B)
        B = np.array(raw, dtype=np.float64)
        if B.ndim != 2 or B.shape[0] != 6 or B.shape[1] < 6:
            raise ValueError(f"Allocator: B must be 6 x n with n >= 6, got shape {B.shape}")
        if not np.all(np.isfinite(B)):
            raise ValueError("Allocator: B must be finite")
        n = B.shape[1]
        if weights is None:
            w = np.ones(n)
        else:
            w = np.array(weights, dtype=np.float64).reshape(-1)
            if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w <= 0.0):
                raise ValueError(f"Allocator: weights must be {n} finite positive numbers, "
                                 f"got {weights!r}")
        w_isqrt = 1.0 / np.sqrt(w)
        Bs = B * w_isqrt  # B W^-1/2
        _, sv, vt = np.linalg.svd(Bs)
        rank = int(np.sum(sv > 1e-10 * sv[0]))
        if rank < 6:
            raise ValueError(f"Allocator: rank(B) = {rank} < 6: not every DOF is actuated")
        self.n = n
        self.B: FloatArray = B
        self.B.setflags(write=False)
        self.f_max_fwd = _limits(f_max_fwd, n, "f_max_fwd")
        self.f_max_rev = _limits(f_max_rev, n, "f_max_rev")
        self._hi = self.f_max_fwd
        self._lo = -self.f_max_rev
        f_scale = float(max(self._hi.max(), -self._lo.min()))
        self._tol = _REL_TOL * f_scale
        self._flag_tol = _FLAG_REL_TOL * f_scale
        # f0 = W^-1 B^T (B W^-1 B^T)^-1 tau
        self.pinv: FloatArray = (w_isqrt[:, None] * np.linalg.pinv(Bs))
        self.pinv.setflags(write=False)
        # W-orthonormal null-space basis (n, k): B N = 0, N^T W N = I
        self.null_space: FloatArray = w_isqrt[:, None] * vt[rank:].T
        self.null_space.setflags(write=False)
        #: Thrusters the null space cannot move: tau alone fixes their thrust.
        self.rigid: BoolArray = np.linalg.norm(self.null_space, axis=1) <= 1e-9 * float(
            np.abs(self.null_space).max(initial=1.0))
        self.rigid.setflags(write=False)
        self._prepare_projection()
        self._prepare_lp()
        # compile (or load) the kernels now, not in the first saturated period, with the
        # argument types of every caller (the limits read-only, allocate_within's bounds
        # writable: numba compiles each combination apart)
        self._prioritised(np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        self._vertex_search(None, np.ones(n))
        self._least_null_move(np.zeros(n), self._lo.copy(), self._hi.copy())

    @classmethod
    def from_params(cls, params: VehicleParams, voltage: float | None = None,
                    weights: ArrayLike | None = None, *,
                    attitude_first: bool = False) -> Allocator:
        """Allocator of a vehicle with T200 limits at ``voltage`` (V; default the nominal)."""
        from rovpilot.vehicle import t200

        layout = params.thrusters
        volt = layout.voltage if voltage is None else voltage
        f_fwd, f_rev = t200.thrust_limits(volt)
        return cls(thrust_matrix(layout.positions, layout.directions), f_fwd, f_rev, weights,
                   attitude_first=attitude_first)

    # --- precomputation --------------------------------------------------------------------
    def _prepare_projection(self) -> None:
        """Linear maps z_S = G_S^T (G_S G_S^T)^-1 h_S for every candidate active set S.

        Constraints G z <= h with G = [N; -N], h = [hi - f0; f0 - lo]; the least-|z| point
        of the polygon is the projection of 0 onto the affine hull of some active set.
        """
        N = self.null_space
        k = N.shape[1]
        G = np.vstack([N, -N])
        scale = max(float(np.abs(G).max()), 1e-300) if k else 1.0
        rows = [i for i in range(G.shape[0]) if k and np.linalg.norm(G[i]) > 1e-12 * scale]
        maps: list[FloatArray] = [np.zeros((k, G.shape[0]))] if k else []  # z = 0
        for size in range(1, k + 1):
            count = math.comb(len(rows), size)
            if count > _MAX_CANDIDATES:
                raise ValueError(f"Allocator: null space of dimension {k} is too large to "
                                 "enumerate; use fewer thrusters")
            for subset in itertools.combinations(rows, size):
                Gs = G[list(subset)]
                gram = Gs @ Gs.T
                if np.linalg.cond(gram) > 1e10:
                    continue
                full = np.zeros((k, G.shape[0]))
                full[:, list(subset)] = Gs.T @ np.linalg.inv(gram)
                maps.append(full)
        self._G = G
        self._proj = np.ascontiguousarray(
            np.stack(maps) if maps else np.zeros((0, k, G.shape[0])))  # (candidates, k, 2n)
        self._n_cand = len(maps)
        self._h = np.empty(G.shape[0])  # work space of the kernels
        self._zc = np.empty(max(k, 1))

    def _prepare_lp(self) -> None:
        """Precomputed vertex candidates of max s (see ``_max_feasible_scale``).

        A vertex is fixed by k + 1 active rows sigma_j (s f0_i + N_i z) = b_j, with
        sigma = +1 for thruster i's upper limit (b = hi_i) and -1 for its lower limit
        (b = -lo_i). Rows i and n + i are never active together, and the bounds
        0 <= s <= 1 never at the optimum (s = 0 is interior, s = 1 was infeasible), so a
        candidate is k + 1 distinct thrusters and one side of each. Writing the system as
        [x | M] (s, z) = b with x = sigma f0 (depends on tau) and M = sigma N (constant),
        Cramer's rule gives s = (b . q) / (x . q) with q the signed minors of M, and then
        z = M^+ (b - s x): only a few vectorised products per call.
        """
        N = self.null_space
        n, k = N.shape
        count = math.comb(n, k + 1) * 2 ** (k + 1)
        if count > _MAX_CANDIDATES:
            raise ValueError(f"Allocator: null space of dimension {k} is too large to "
                             "enumerate; use fewer thrusters")
        thr_list, sgn_list = [], []
        for thr in itertools.combinations(range(n), k + 1):
            for sides in itertools.product((1.0, -1.0), repeat=k + 1):
                thr_list.append(thr)
                sgn_list.append(sides)
        thr_arr = np.array(thr_list, dtype=np.intp).reshape(-1, k + 1)
        sgn_arr = np.array(sgn_list).reshape(-1, k + 1)
        M = sgn_arr[..., None] * N[thr_arr]  # (m, k+1, k)
        rows = np.arange(k + 1)
        q = np.stack([(-1.0) ** j * np.linalg.det(M[:, rows != j, :]) for j in rows], axis=1)
        b = np.where(sgn_arr > 0.0, self._hi[thr_arr], -self._lo[thr_arr])
        scale = max(float(np.abs(N).max()), 1.0) ** k if k else 1.0
        keep = np.abs(q).max(axis=1) > 1e-10 * scale  # M of full column rank
        self._lp_thr = np.ascontiguousarray(thr_arr[keep])
        self._lp_sgn = np.ascontiguousarray(sgn_arr[keep])
        self._lp_q = np.ascontiguousarray(q[keep])
        self._lp_b = np.ascontiguousarray(b[keep])
        self._lp_num = np.einsum("ij,ij->i", b[keep], q[keep])
        self._lp_pinv = np.ascontiguousarray(
            np.linalg.pinv(M[keep]) if k else np.zeros((int(keep.sum()), 0, 1)))
        m = self._lp_thr.shape[0]
        self._s_buf = np.empty(m)  # work space of the vertex kernel
        self._z_buf = np.empty((m, max(k, 1)))
        self._ok_buf = np.empty(m, dtype=np.bool_)
        self._rhs = np.empty(k + 1)
        self._zw = np.empty(max(k, 1))
        self._zero = np.zeros(n)
        self._base = np.empty(n)  # work space of the prioritised kernel
        self._d = np.empty(n)
        self._k = np.empty(3)
        self._zo = np.empty(max(k, 1))
        self._work = np.empty(n)

    # --- allocation ---------------------------------------------------------------------------
    @staticmethod
    def _check_tau(tau: ArrayLike) -> FloatArray:
        t = np.asarray(tau, dtype=np.float64)
        if t.shape != (6,):
            raise ValueError(f"Allocator.allocate: tau must have shape (6,), got {t.shape}")
        if not np.isfinite(t).all():
            raise ValueError(f"Allocator.allocate: tau must be finite, got {t.tolist()}")
        return t

    def allocate(self, tau: ArrayLike) -> AllocationResult:
        """Thrusts for the generalized force ``tau`` (6,: X Y Z N, K M N N m, body frame)."""
        t = self._check_tau(tau)
        f0 = self.pinv @ t
        hi, lo, tol = self._hi, self._lo, self._tol
        if (f0 <= hi + tol).all() and (f0 >= lo - tol).all():
            f = np.minimum(np.maximum(f0, lo), hi)
            flag = self._flag_tol
            return AllocationResult(f, (f >= hi - flag) | (f <= lo + flag), t.copy(), 1.0)
        return self._saturated(t, f0)

    def allocate_within(self, tau: ArrayLike, lower: ArrayLike,
                        upper: ArrayLike) -> AllocationResult | None:
        """Least-effort thrusts for ``tau`` (6,) with every thruster also inside
        [``lower``_i, ``upper``_i] (N, one pair per thruster; -inf / inf leave a side to the
        thrust limit), or None when no allocation inside those bounds produces ``tau``
        exactly. ``rovpilot.vehicle.direction_hold`` uses it to keep a thruster on one side
        of zero and let the others carry the demand. ``saturated`` flags the thrust limits
        only; ``scale`` is 1."""
        t = self._check_tau(tau)
        lo = np.maximum(self._lo, np.asarray(lower, dtype=np.float64).reshape(self.n))
        hi = np.minimum(self._hi, np.asarray(upper, dtype=np.float64).reshape(self.n))
        if np.any(lo > hi + self._tol):
            raise ValueError("Allocator.allocate_within: lower must not exceed upper")
        f0 = self.pinv @ t
        tol = self._tol
        if not ((f0 <= hi + tol).all() and (f0 >= lo - tol).all()):
            z = self._least_null_move(f0, lo, hi)
            if z is None:
                return None
            f0 = f0 + self.null_space @ z
        f = np.minimum(np.maximum(f0, lo), hi)
        flag = self._flag_tol
        return AllocationResult(f, (f >= self._hi - flag) | (f <= self._lo + flag),
                                self.B @ f, 1.0)

    def _prioritised(self, t: FloatArray) -> AllocationResult | None:
        """Attitude first: the moments of ``t`` in full and each force axis i at the
        largest fraction k_i that fits (module docstring), or None when the moments alone
        do not fit. Bounded: at most 4 + 3 ``_PASSES`` line searches (one compiled kernel,
        on precomputed matrices and work space), then the least-effort move."""
        fm = self.pinv[:, 3:] @ t[3:]
        if self._fit(fm) is None:
            return None
        cols = self.pinv[:, :3] * t[:3]  # (n, 3): each force axis's full demand
        # the axes whose demand moves some thruster by more than the tolerance
        want = np.abs(cols).max(axis=0) > self._tol
        _prioritised_kernel(fm, cols, want, _PASSES, _RISE_MIN, self._proj, self._G,
                            self._work, self._h, self._zc, self._lp_thr, self._lp_sgn,
                            self._lp_q, self._lp_b, self._lp_num, self._lp_pinv,
                            self.null_space, self._lo, self._hi, self._tol, self._s_buf,
                            self._z_buf, self._ok_buf, self._rhs, self._zw, self._zo,
                            self._base, self._d, self._k)
        k = self._k.copy()
        f0 = self.pinv @ np.concatenate([k * t[:3], t[3:]])
        z = self._least_null_move(f0)  # the least effort for what is achieved
        if z is None:  # at a degenerate vertex (round-off): the exact LP's point
            s, z = self._vertex_search(None, f0)
            f0 = s * f0
        f = np.minimum(np.maximum(f0 + self.null_space @ z, self._lo), self._hi)
        flag = self._flag_tol
        saturated = (f >= self._hi - flag) | (f <= self._lo + flag)
        scale = float(k[want].min()) if want.any() else 1.0
        return AllocationResult(f, saturated, self.B @ f, scale)

    def _saturated(self, t: FloatArray, f0: FloatArray) -> AllocationResult:
        hi, lo, flag = self._hi, self._lo, self._flag_tol
        z = self._least_null_move(f0)
        if self.attitude_first and z is None:
            kept = self._prioritised(t)
            if kept is not None:
                return kept
            moments = t.copy()  # the moments alone do not fit: scale them, no forces
            moments[:3] = 0.0
            t, f0 = moments, self.pinv @ moments
        scale = 1.0
        if z is None:
            scale, z_vertex = self._max_feasible_scale(f0)
            # at the largest scale the feasible z form a point or a segment: prefer its
            # least-effort point; the LP vertex is the fallback (round-off at a point)
            z = self._least_null_move(scale * f0)
            if z is None:
                z = z_vertex
        f = scale * f0 + self.null_space @ z
        f = np.minimum(np.maximum(f, lo), hi)
        saturated = (f >= hi - flag) | (f <= lo + flag)
        return AllocationResult(f, saturated, self.B @ f, float(scale))

    def _least_null_move(self, f0: FloatArray, lo: FloatArray | None = None,
                         hi: FloatArray | None = None) -> FloatArray | None:
        """Least-|z| null-space move that puts f0 + N z inside [lo, hi] (default the thrust
        limits), or None. The candidate maps depend on N only, so any bounds work."""
        if self._n_cand == 0:
            return None
        z = np.empty(self.null_space.shape[1])
        found = _null_move_kernel(self._proj, self._G, f0, self._lo if lo is None else lo,
                                  self._hi if hi is None else hi, self._tol, self._h,
                                  self._zc, z)
        return z if found else None

    def _max_feasible_scale(self, f0: FloatArray) -> tuple[float, FloatArray]:
        """max s in [0, 1] with lo <= s f0 + N z <= hi for some z: (s, z) by vertex
        enumeration (exact); ties in s are broken by the least |z| (least effort)."""
        return self._vertex_search(None, f0)

    def _fit(self, f0: FloatArray) -> FloatArray | None:
        """A null-space move z that puts ``f0`` inside the limits, or None: the least one
        when the feasible z form a polygon, else (a point or a segment, where the candidate
        active sets are singular) the exact LP's."""
        z = self._least_null_move(f0)
        if z is not None:
            return z
        s, z = self._vertex_search(None, f0)
        return z if s >= 1.0 - 1e-12 else None

    def _vertex_search(self, a: FloatArray | None, d: FloatArray) -> tuple[float, FloatArray]:
        """The vertex enumeration of ``_prepare_lp`` for max s with lo <= a + s d + N z <=
        hi (a = None: zero), s not above 1: (s, z)."""
        z = np.zeros(self.null_space.shape[1])
        s = _vertex_kernel(self._zero if a is None else a, d, self._lp_thr, self._lp_sgn,
                           self._lp_q, self._lp_b, self._lp_num, self._lp_pinv,
                           self.null_space, self._lo, self._hi, self._tol, self._s_buf,
                           self._z_buf, self._ok_buf, self._rhs, self._zw, z)
        if s < 0.0:  # round-off only (s = 0 fits): stay where we are
            z0 = None if a is None else self._least_null_move(a)
            return 0.0, z if z0 is None else z0
        return min(s, 1.0), z
