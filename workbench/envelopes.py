"""Optimal attenuation envelopes: Step 1 of seed 001 (section III.A).

At every frequency of the structural band, find the largest gains ``f_j =
|F_j|`` in (0, 1] of the sensor-path filters such that every sensor and every
actuator loop, broken one at a time with the others closed, has a BOUNDED gain
below ``10^(-margin_db/20)`` (8 dB gain stabilisation, MIL-F-9490D), for every
configuration at once.  Collated over frequency these are the envelopes
``X_env`` of seed 001, Fig. 3 (dashed lines); their Bode phase at the rigid-body
crossover (:mod:`workbench.bode`) is the least lag any filter meeting them can
have (Table 1).

Formulation (also in :data:`FORMULATION`, written into every output).
Loop convention ``u = -C F y``, ``y = P u``, ``F = diag(f)``.  Only the filter
magnitudes are variables, so the loop is described by entry magnitudes ``M``
that are LINEAR in ``f``:

* sensor point, ``L = P C F``: ``M_ij = |(P C)_ij| f_j`` exactly (with
  magnitude-only plant data ``|P C|`` is replaced by its bound ``|P| |C|``);
* actuator point, ``L = C F P``: ``M_lm = sum_j |C_lj| f_j |P_jm|`` (a bound).

The bounded gain of loop ``i`` (Eqs. 1-2 of seed 001 generalised from two
nested 3x3 steps to n loops) is ``b_i = M_ii + M_io (I - M_oo)^-1 M_oi``, valid
when the spectral radius of ``M_oo`` is below 1 (the seed's conditions 1a, 1b,
2a, 2b); then ``|T_i| <= b_i`` for every filter phase.  The requirement is
``b_i <= g = 10^(-margin_db/20)`` for all loops and configurations.

Geometric program.  With auxiliary positive variables ``X`` standing for the
closed-loop inverse, ``X >= M_oi + M_oo X`` entrywise and ``M_ii + M_io X <= g``
are posynomial <= monomial constraints; any positive ``X`` meeting the first
forces ``rho(M_oo) < 1`` and ``X >= (I - M_oo)^-1 M_oi``, so the pair is
equivalent to the seed's bound.  The seed minimises the weighted sum of
attenuations ``sum_j w_j m_j``; with the attenuation in dB, ``m_j = -20
log10 f_j``, that is ``minimize prod_j f_j^-w_j`` -- a monomial objective, hence
a GP (a linear attenuation ``1 - f_j`` would not be).  Weights of zero are
raised to ``TIE_WEIGHT`` times the largest so that the optimum is unique (among
equally good allocations, attenuate the unweighted paths least).  A floor
``f_j >= 10^(min_gain_db/20)`` (default -60 dB, the depth of a deep notch)
keeps the problem bounded; a frequency that fails even there is reported
infeasible.  Data magnitudes below ``COEFF_FLOOR`` are raised to it (a GP needs
positive coefficients; this can only make the bound more conservative).

Two solvers of that GP:

* :class:`GPModel` -- cvxpy, ``gp=True``, Clarabel, compiled ONCE with
  Parameters (DPP) and re-solved frequency by frequency;
* :func:`solve_weighted` with ``solver="fast"`` -- an independent formulation:
  eliminate the auxiliaries with the identity ``b_i = 1 - 1/[(I - M)^-1]_ii``
  (Schur complement), so the constraint is ``ln R_ii(e^x) <= -ln(1 - g)`` with
  ``R = (I - M)^-1``; ``ln R_ii`` is convex in ``x = ln f`` (``R`` is a power
  series in ``M`` with non-negative coefficients) and ``I - M`` is a
  nonsingular M-matrix exactly when ``R >= 0``.  A batched log-barrier Newton
  method then solves every frequency at once with analytic gradients and
  Hessians (5 variables per frequency instead of 5 + 130).

Allocations: constant weights (seed III.A.1); the variable weights of seed
III.A.2, ``minimize exp(W * Phi_{k-1}) . [Phi_k(X_k) - Phi_{k-1}]`` with the
partial phase lags ``Phi`` in radians (:func:`variable_weight_envelopes`); and,
beyond the seed, the MINIMAX allocation that minimises the largest Bode lag
over the sensor paths as one convex program over all frequencies
(:func:`minimax_envelopes`).  Because the lag of path j is ``sum_k a_k (-ln
f_jk)`` with kernel weights ``a_k > 0`` above the crossover, a weighted sum of
LAGS is exactly the seed's weighted sum of dB attenuations with the same
weights at every frequency; the minimax optimum is therefore the weighted
allocation for the weights ``lambda*`` (its multipliers), which the seed's
iterative weight tuning (Table 1, item A.4) approximates.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._files import atomic_path, atomic_write_text
from .bode import bode_kernel
from .errors import InputFileError, ValidationError
from .frequency_response import as_frequency_hz
from .loops import magnitude_bound
from .sct_hdf5 import SCTData

__all__ = [
    "FORMULATION", "TIE_WEIGHT", "COEFF_FLOOR", "EnvelopeProblem", "EnvelopeResult", "PhaseRow",
    "GPModel", "loop_gain_bounds", "solve_weighted", "weighted_envelopes", "variable_weight_envelopes",
    "minimax_envelopes", "minimax_cvxpy", "phase_table", "read_envelopes",
]

TIE_WEIGHT = 1e-3
COEFF_FLOOR = 1e-12
_FORMAT = "workbench-envelopes"

FORMULATION = """\
Optimal attenuation envelopes (seed 001, Step 1). Loop u = -C F y, y = P u, F = diag(f), f_j = |F_j| in
[10^(min_gain_db/20), 1]. Entry magnitudes, linear in f: sensor point (L = P C F) M_ij = |(P C)_ij| f_j
(|P| |C| for magnitude-only plant data); actuator point (L = C F P) M_lm = sum_j |C_lj| f_j |P_jm| (a bound).
Bounded broken-loop gain of loop i (Eqs. 1-2 of seed 001, n loops): b_i = M_ii + M_io (I - M_oo)^-1 M_oi,
valid when rho(M_oo) < 1; equivalently b_i = 1 - 1/[(I - M)^-1]_ii with I - M a nonsingular M-matrix.
Constraint: b_i <= 10^(-margin_db/20) for every sensor and actuator loop of every configuration.
At each in-band frequency: minimize sum_j w_j * (-20 log10 f_j) (weighted attenuations in dB), i.e. the
monomial prod_j f_j^-w_j: a geometric program (auxiliaries X >= M_oi + M_oo X, M_ii + M_io X <= g).
Zero weights are raised to 1e-3 x the largest. Outside the band f = 1 (0 dB).
Phase lag: Bode gain-phase integral at crossover_hz, exact for piecewise-linear ln|F| in ln(f),
flat (0 dB) beyond the grid. Variable weights (seed 001 III.A.2): weights exp(W_j * Phi_{k-1,j}),
Phi the partial lag in radians from lower frequencies. Minimax: minimize max_j lag_j over all frequencies
at once subject to the same per-frequency constraints.
"""


# ====================================================================== problem data
@dataclass(frozen=True, eq=False)
class EnvelopeProblem:
    """The Step-1 data: loop coefficient magnitudes at the in-band frequencies.

    Arrays cover the ``nb`` in-band frequencies (``in_band`` mask over the full
    grid), for ``nc`` configurations:

    * ``sensor_gain [nb, nc, ny, ny]`` -- ``|(P C)_ij|`` (``(|P| |C|)_ij`` for
      magnitude-only data): sensor-point ``M = sensor_gain * f_j``;
    * ``controller_gain [nb, nc, nu, ny]`` -- ``|C|``, ``plant_gain [nb, nc, ny, nu]``
      -- ``|P|``: actuator-point ``M = |C| diag(f) |P|``.

    ``kernel`` ``[nf]`` is the Bode kernel on the full grid (radians of phase
    per neper of gain at ``crossover_hz``).
    """

    frequency_hz: np.ndarray
    sensors: tuple[str, ...]
    actuators: tuple[str, ...]
    configurations: tuple[str, ...]
    in_band: np.ndarray
    sensor_gain: np.ndarray
    controller_gain: np.ndarray
    plant_gain: np.ndarray
    margin_db: float = 8.0
    band_hz: tuple[float, float] = (0.0, np.inf)
    crossover_hz: float = 1.0
    min_gain_db: float = -60.0
    magnitude_only: tuple[str, ...] = ()
    source: str = ""
    kernel: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
        if self.kernel is None:
            object.__setattr__(self, "kernel", bode_kernel(self.frequency_hz, self.crossover_hz, "flat"))

    # ------------------------------------------------------------ builders
    @classmethod
    def from_sct(cls, data: SCTData, *, margin_db: float = 8.0, band_hz=None, crossover_hz: float = 1.0,
                 min_gain_db: float = -60.0, configurations=None, path=None) -> EnvelopeProblem:
        """Build the problem from an SCT data set (plant per configuration and controller).

        ``band_hz`` defaults to the file's ``structural_band_hz``, else the whole
        grid.  ``path`` names the file in error messages.
        """
        where = path if path is not None else (data.title or "SCT data")
        if data.controller is None:
            raise InputFileError(where, "/controller", "missing: the envelopes need the control law C "
                                 "(sensor -> actuator) to form the loop P C F")
        margin_db = float(margin_db)
        if not (np.isfinite(margin_db) and margin_db > 0):
            raise ValidationError(f"margin_db: must be finite and > 0, got {margin_db}")
        min_gain_db = float(min_gain_db)
        if not (np.isfinite(min_gain_db) and min_gain_db < 0):
            raise ValidationError(f"min_gain_db: must be finite and < 0, got {min_gain_db}")
        crossover_hz = float(crossover_hz)
        if not (np.isfinite(crossover_hz) and crossover_hz > 0):
            raise ValidationError(f"crossover_hz: must be finite and > 0, got {crossover_hz}")
        f = data.frequency_hz
        if band_hz is None:
            band_hz = data.structural_band_hz or (float(f[0]), float(f[-1]))
        lo, hi = (float(x) for x in band_hz)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise ValidationError(f"band_hz: must be 0 < lo < hi, got {band_hz}")
        in_band = (f >= lo) & (f <= hi)
        if not in_band.any():
            raise ValidationError(f"band_hz: [{lo:g}, {hi:g}] Hz holds no frequency of the data "
                                  f"({f[0]:g}-{f[-1]:g} Hz)")
        cfgs = data.configurations if configurations is None else tuple(configurations)
        for c in cfgs:
            if c not in data.plant:
                raise ValidationError(f"configurations: no configuration {c!r} (have {list(data.plant)})")
        ctrl = data.controller[in_band]                                     # [nb, nu, ny]
        c_abs = np.abs(ctrl)
        sens, plant = [], []
        for c in cfgs:
            p = data.plant[c][in_band]
            if np.iscomplexobj(p):
                sens.append(np.abs(p @ ctrl))
            else:
                sens.append(np.abs(p) @ c_abs)
            plant.append(np.abs(p))
        floor = COEFF_FLOOR
        sensor_gain = np.maximum(np.stack(sens, axis=1), floor)
        plant_gain = np.maximum(np.stack(plant, axis=1), floor)
        controller_gain = np.maximum(np.broadcast_to(c_abs[:, None], (c_abs.shape[0], len(cfgs)) + c_abs.shape[1:]),
                                     floor).copy()
        for a in (sensor_gain, plant_gain, controller_gain):
            a.setflags(write=False)
        return cls(f, data.outputs, data.inputs, tuple(cfgs), in_band, sensor_gain, controller_gain, plant_gain,
                   margin_db, (lo, hi), crossover_hz, min_gain_db,
                   tuple(c for c in cfgs if data.is_magnitude_only(c)), str(path or data.source or data.title))

    # ------------------------------------------------------------ properties
    @property
    def limit(self) -> float:
        """The largest allowed bounded gain ``g = 10^(-margin_db/20)``."""
        return 10.0 ** (-self.margin_db / 20.0)

    @property
    def x_min(self) -> float:
        """The floor of ``ln f`` (``min_gain_db`` in nepers)."""
        return self.min_gain_db * np.log(10.0) / 20.0

    @property
    def band_frequency_hz(self) -> np.ndarray:
        return self.frequency_hz[self.in_band]

    @property
    def n_sensors(self) -> int:
        return len(self.sensors)

    @property
    def band_kernel(self) -> np.ndarray:
        """Bode kernel at the in-band frequencies (rad per neper)."""
        return self.kernel[self.in_band]

    def subset(self, index) -> EnvelopeProblem:
        """The same problem restricted to some in-band frequencies (index into the band)."""
        index = np.asarray(index)
        band_idx = np.flatnonzero(self.in_band)[index]
        keep = np.zeros_like(self.in_band)
        keep[band_idx] = True
        sel = np.flatnonzero(keep[self.in_band])
        return EnvelopeProblem(self.frequency_hz, self.sensors, self.actuators, self.configurations, keep,
                               self.sensor_gain[sel], self.controller_gain[sel], self.plant_gain[sel],
                               self.margin_db, self.band_hz, self.crossover_hz, self.min_gain_db,
                               self.magnitude_only, self.source, self.kernel)


# ============================================================ the bound (batched)
def _inverse_terms(left, right, f, order):
    """``R = (I - M)^-1`` for ``M = left diag(f) right`` (``right=None``: identity), and derivatives.

    ``left [K, C, n, m]``, ``right [K, C, m, n]``, ``f [K, m]``.  Returns ``d =
    diag R [K, C, n]``, ``ok [K]`` (``R >= 0``: ``I - M`` a nonsingular
    M-matrix), and with ``order >= 1`` the gradient ``[K, C, n, m]`` (``order=2``:
    and the Hessian ``[K, C, n, m, m]``) of ``ln R_ii`` with respect to ``x = ln f``:
    ``dR/dx_j = R (dM/dx_j) R`` with ``dM/dx_j = f_j left[:, j] right[j, :]``.
    """
    cf = left * f[:, None, None, :]
    m_mat = cf if right is None else cf @ right
    n = m_mat.shape[-1]
    a = np.eye(n) - m_mat
    try:
        r = np.linalg.inv(a)
    except np.linalg.LinAlgError:
        r = np.full_like(a, np.nan)
        for k in range(a.shape[0]):            # only when some matrix is exactly singular
            try:
                r[k] = np.linalg.inv(a[k])
            except np.linalg.LinAlgError:
                pass
    d = np.diagonal(r, axis1=-2, axis2=-1)
    ok = np.all(r >= 0, axis=(1, 2, 3)) & np.all(np.isfinite(r), axis=(1, 2, 3))
    if order == 0:
        return d, ok, None, None
    u = r @ left                                            # [K, C, n, m]
    v = r if right is None else right @ r                   # [K, C, m, n]
    w = u if right is None else right @ u                   # [K, C, m, m]
    vt = np.swapaxes(v, -1, -2)                             # vt[i, j] = V_ji
    fb = f[:, None, None, :]
    gr = u * fb * vt                                        # dR_ii/dx_j = f_j U_ij V_ji
    gl = gr / d[..., None]
    if order == 1:
        return d, ok, gl, None
    uf, vf = u * fb, vt * fb                                # f_j U_ij, f_l V_li
    e = uf[..., :, :, None] * w[..., None, :, :] * vf[..., :, None, :]   # f_j f_l U_ij W_jl V_li
    hr = e + np.swapaxes(e, -1, -2)
    idx = np.arange(f.shape[1])
    hr[..., idx, idx] += gr
    hl = hr / d[..., None, None] - gl[..., :, None] * gl[..., None, :]
    return d, ok, gl, hl


def loop_gain_bounds(problem: EnvelopeProblem, gain, index=None) -> tuple[np.ndarray, np.ndarray]:
    """The seed's bounded broken-loop gains for filter gains ``gain [nb, ny]`` (linear, > 0).

    Returns ``(sensor [nb, nc, ny], actuator [nb, nc, nu])``: ``M_ii + M_io (I -
    M_oo)^-1 M_oi`` on the entry magnitudes ``M`` of the formulation, the bound on
    ``|T_i|`` for every filter phase, ``inf`` where ``rho(M_oo) >= 1`` (the seed's
    conditions 1-2 fail) -- evaluated by :func:`workbench.loops.magnitude_bound`.
    ``index`` restricts to some in-band frequencies.
    """
    g = np.asarray(gain, float)
    sl = slice(None) if index is None else index
    m_s = problem.sensor_gain[sl] * g[:, None, None, :]
    m_a = np.einsum("kclj,kj,kcjm->kclm", problem.controller_gain[sl], g, problem.plant_gain[sl])
    return magnitude_bound(m_s).bound, magnitude_bound(m_a).bound


class _Barrier:
    """Log-barrier of one frequency's feasible set, batched over frequencies.

    Constraints per frequency: ``ln R_ii <= -ln(1 - g)`` for every loop and
    configuration (sensor and actuator points), ``x_min < x_j < 0``.
    """

    def __init__(self, problem: EnvelopeProblem, index=None):
        sl = slice(None) if index is None else np.asarray(index)
        self.points = ((problem.sensor_gain[sl], None), (problem.controller_gain[sl], problem.plant_gain[sl]))
        self.log_rmax = -np.log1p(-problem.limit)
        self.x_min = problem.x_min
        self.k = self.points[0][0].shape[0]
        nc, ny, nu = problem.sensor_gain.shape[1], problem.sensor_gain.shape[2], problem.controller_gain.shape[2]
        self.m = ny
        self.n_constraints = nc * (ny + nu) + 2 * ny

    def feasible(self, x, idx=None, strict=True) -> np.ndarray:
        """Whether ``x [K, m]`` meets every loop constraint (the box is not checked)."""
        ok = np.ones(x.shape[0], bool)
        for left, right in self.points:
            if idx is not None:
                left = left[idx]
                right = None if right is None else right[idx]
            d, good, _, _ = _inverse_terms(left, right, np.exp(x), 0)
            with np.errstate(invalid="ignore", divide="ignore"):
                h = np.log(d) - self.log_rmax
            ok &= good & (np.all(h < 0, axis=(1, 2)) if strict else np.all(h <= 1e-12, axis=(1, 2)))
        return ok

    def constraints(self, x, idx=None, order=2):
        """Loop constraints ``h = ln R_ii - ln r_max <= 0`` of every loop and configuration.

        Returns ``h [K, L]`` (``inf`` where ``I - M`` is not a nonsingular M-matrix),
        with ``order >= 1`` the gradients ``[K, L, m]`` and with ``order=2`` the
        Hessians ``[K, L, m, m]`` with respect to ``x = ln f``.
        """
        f = np.exp(x)
        kk = x.shape[0]
        hs, gs, hh = [], [], []
        for left, right in self.points:
            if idx is not None:
                left = left[idx]
                right = None if right is None else right[idx]
            d, good, gl, hl = _inverse_terms(left, right, f, order)
            with np.errstate(invalid="ignore", divide="ignore"):
                h = np.log(d) - self.log_rmax
            h = np.where(good[:, None, None] & np.isfinite(h), h, np.inf)
            hs.append(h.reshape(kk, -1))
            if order >= 1:
                gs.append(gl.reshape(kk, -1, self.m))
            if order == 2:
                hh.append(hl.reshape(kk, -1, self.m, self.m))
        h = np.concatenate(hs, axis=1)
        g = np.concatenate(gs, axis=1) if order >= 1 else None
        hess = np.concatenate(hh, axis=1) if order == 2 else None
        return h, g, hess

    def evaluate(self, x, idx=None, order=2):
        """Barrier value ``[K]`` (``inf`` outside), and with ``order=2`` gradient and Hessian."""
        kk = x.shape[0]
        val = np.zeros(kk)
        grad = np.zeros((kk, self.m)) if order else None
        hess = np.zeros((kk, self.m, self.m)) if order else None
        inside = np.all((x < 0) & (x > self.x_min), axis=1)
        f = np.exp(x)
        for left, right in self.points:
            if idx is not None:
                left = left[idx]
                right = None if right is None else right[idx]
            d, good, gl, hl = _inverse_terms(left, right, f, order)
            with np.errstate(invalid="ignore", divide="ignore"):
                s = self.log_rmax - np.log(d)                       # slack > 0
            good &= np.all(s > 0, axis=(1, 2))
            inside &= good
            s = np.where(good[:, None, None], s, 1.0)
            val -= np.sum(np.log(s), axis=(1, 2))
            if order:
                grad += np.sum(gl / s[..., None], axis=(1, 2))
                outer = gl[..., :, None] * gl[..., None, :] / (s ** 2)[..., None, None]
                hess += np.sum(hl / s[..., None, None] + outer, axis=(1, 2))
        xs = np.where(inside[:, None], x, 0.5 * self.x_min)
        lo = xs - self.x_min
        val -= np.sum(np.log(-xs) + np.log(lo), axis=1)
        val = np.where(inside, val, np.inf)
        if order:
            grad += -1.0 / xs - 1.0 / lo
            idx_m = np.arange(self.m)
            hess[:, idx_m, idx_m] += 1.0 / xs ** 2 + 1.0 / lo ** 2
        return val, grad, hess

    def start(self):
        """A strictly feasible point per frequency, and which frequencies are feasible at all.

        The bound grows with every ``f_j``, so a frequency is feasible iff it is at
        the floor; the start is ``theta * x_min`` for the smallest feasible theta
        on a ladder (closest to no attenuation).
        """
        x0 = np.full((self.k, self.m), np.nan)
        todo = np.ones(self.k, bool)
        for theta in (0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995, 0.999,
                      0.9999, 1 - 1e-6):
            if not todo.any():
                break
            idx = np.flatnonzero(todo)
            x = np.full((idx.size, self.m), theta * self.x_min)
            ok = self.feasible(x, idx)
            x0[idx[ok]] = x[ok]
            todo[idx[ok]] = False
        return x0, ~todo


# ============================================================ fast batched solver
def _newton_center(barrier, x, cost, tau, idx, tol=1e-10, max_iter=100):
    """Minimise ``tau * cost . x + barrier(x)`` for the frequencies ``idx`` (in place on ``x``).

    Damped Newton with a backtracking (Armijo) line search per frequency; the
    decrease is computed as a difference of barrier values plus the exact change
    of the linear term, so large ``tau`` does not swamp it in rounding.
    """
    active = idx.copy()
    for _ in range(max_iter):
        if active.size == 0:
            break
        xa = x[active]
        val, g, h = barrier.evaluate(xa, active)
        g = g + tau * cost[active]
        dx = -np.linalg.solve(h, g[..., None])[..., 0]
        dec = -np.sum(g * dx, axis=1)
        done = dec / 2 <= tol
        step = np.ones(active.size)
        todo = ~done
        for _ls in range(40):
            if not todo.any():
                break
            ti = np.flatnonzero(todo)
            xt = xa[ti] + step[ti, None] * dx[ti]
            vt, _, _ = barrier.evaluate(xt, active[ti], order=0)
            change = (vt - val[ti]) + tau * step[ti] * np.sum(cost[active[ti]] * dx[ti], axis=1)
            accept = change <= -0.25 * step[ti] * dec[ti] + 1e-13 * np.abs(val[ti])
            step[ti[~accept]] *= 0.5
            todo[ti[accept]] = False
        move = ~done & ~todo
        x[active[move]] = xa[move] + step[move, None] * dx[move]
        active = active[move & (step > 1e-5)]     # converged, or a tiny step: at rounding level
    return x


def _primal_dual(barrier, cost, x0, idx, *, tol=1e-9, mu=5.0, max_iter=120):
    """Primal-dual interior point for ``min cost . x`` s.t. loop and box constraints, batched.

    The method of Boyd & Vandenberghe, *Convex Optimization*, section 11.7, per
    frequency: Newton steps on the modified KKT conditions ``cost + sum lam_i
    grad h_i = 0``, ``-lam_i h_i = 1/t`` with ``t = mu * ncon / eta`` (``eta`` the
    surrogate duality gap), a step that keeps ``lam > 0`` and ``h < 0``, and
    backtracking on the KKT residual norm.  Stops when ``eta <= tol`` and the
    dual residual is below ``tol``.  Returns ``x [len(idx), m]`` and a
    ``converged`` mask (a frequency whose line search stalls against a curved
    constraint boundary is reported not converged; the caller re-solves it with
    the barrier method).
    """
    m = barrier.m
    x = x0[idx].copy()
    c = cost[idx]
    kk = idx.size
    h, _, _ = barrier.constraints(x, idx, 0)
    hb = np.concatenate([x, barrier.x_min - x], axis=1)
    lam = 1.0 / -h
    lamb = 1.0 / -hb
    ncon = h.shape[1] + hb.shape[1]
    eye = np.eye(m)
    act = np.arange(kk)
    converged = np.zeros(kk, bool)

    def residual(xv, hv, gv, lv, lbv, t, cv):
        hbv = np.concatenate([xv, barrier.x_min - xv], axis=1)
        rd = cv + np.einsum("kl,klj->kj", lv, gv) + lbv[:, :m] - lbv[:, m:]
        rc = np.concatenate([-lv * hv, -lbv * hbv], axis=1) - 1.0 / t[:, None]
        return np.sqrt(np.sum(rd ** 2, axis=1) + np.sum(rc ** 2, axis=1)), rd

    for _ in range(max_iter):
        if act.size == 0:
            break
        xa, la, lba, ca = x[act], lam[act], lamb[act], c[act]
        ha, ga, hha = barrier.constraints(xa, idx[act], 2)
        hba = np.concatenate([xa, barrier.x_min - xa], axis=1)
        eta = -(np.sum(ha * la, axis=1) + np.sum(hba * lba, axis=1))
        t = mu * ncon / eta
        rnorm, rd = residual(xa, ha, ga, la, lba, t, ca)
        done = (eta <= tol) & (np.sqrt(np.sum(rd ** 2, axis=1)) <= tol)
        converged[act[done]] = True
        w = la / -ha
        wb = lba / -hba
        hmat = np.einsum("kl,klij->kij", la, hha) + np.einsum("kl,kli,klj->kij", w, ga, ga)
        hmat += (wb[:, :m] + wb[:, m:])[:, :, None] * eye
        rhs = -(ca + (1.0 / t)[:, None] * (np.einsum("kl,klj->kj", 1.0 / -ha, ga)
                                           + 1.0 / -hba[:, :m] - 1.0 / -hba[:, m:]))
        dx = np.linalg.solve(hmat, rhs[..., None])[..., 0]
        gdx = np.einsum("klj,kj->kl", ga, dx)
        dl = -la + (1.0 / t[:, None] + la * gdx) / -ha
        gbdx = np.concatenate([dx, -dx], axis=1)
        dlb = -lba + (1.0 / t[:, None] + lba * gbdx) / -hba
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.concatenate([np.where(dl < 0, -la / dl, np.inf), np.where(dlb < 0, -lba / dlb, np.inf)],
                                   axis=1)
        step = 0.99 * np.minimum(1.0, np.min(ratio, axis=1))
        pending = ~done
        accepted = np.zeros(act.size, bool)
        for _ls in range(50):
            if not pending.any():
                break
            p = np.flatnonzero(pending)
            xt = xa[p] + step[p, None] * dx[p]
            inside = np.all((xt < 0) & (xt > barrier.x_min), axis=1)
            ht, gt, _ = barrier.constraints(xt, idx[act[p]], 1)
            inside &= np.all(ht < 0, axis=1)
            lt = la[p] + step[p, None] * dl[p]
            lbt = lba[p] + step[p, None] * dlb[p]
            rt, _ = residual(xt, np.where(np.isfinite(ht), ht, 0.0), np.nan_to_num(gt), lt, lbt, t[p], ca[p])
            ok = inside & (rt <= (1.0 - 0.01 * step[p]) * rnorm[p])
            accepted[p[ok]] = True
            pending[p[ok]] = False
            step[p[~ok]] *= 0.5
            small = step[p] < 1e-12
            pending[p[small]] = False
        upd = act[accepted]
        x[upd] = xa[accepted] + step[accepted, None] * dx[accepted]
        lam[upd] = la[accepted] + step[accepted, None] * dl[accepted]
        lamb[upd] = lba[accepted] + step[accepted, None] * dlb[accepted]
        act = act[~done & accepted]
    return x, converged


def _solve_fast(problem: EnvelopeProblem, cost, *, gap=1e-9, warm=None):
    """Minimise ``cost . x`` per in-band frequency (``cost [nb, ny] <= 0``: ``-weights``).

    Primal-dual interior point on all frequencies at once, the barrier method
    where it stalls.  Returns ``(x [nb, ny], feasible [nb], x)``; the last is
    for ``warm=`` of a nearby problem (pulled 10 % towards the interior start).
    """
    barrier = _Barrier(problem)
    nb, m = barrier.k, barrier.m
    x = np.zeros((nb, m))
    zero_ok = barrier.feasible(np.zeros((nb, m)), strict=False)
    x0, feasible = barrier.start()
    x[~feasible] = problem.x_min
    solve = np.flatnonzero(feasible & ~zero_ok)
    scale = np.max(-cost, axis=1, keepdims=True)
    c = cost / np.where(scale > 0, scale, 1.0)
    if warm is not None:                         # a previous optimum, pulled inside the feasible set
        blend = 0.9 * warm[solve] + 0.1 * x0[solve]
        ok = barrier.feasible(blend, solve) & np.all((blend < 0) & (blend > problem.x_min), axis=1)
        x0[solve[ok]] = blend[ok]
    if solve.size == 0:
        return x, feasible, x.copy()
    xs, conv = _primal_dual(barrier, c, x0, solve, tol=gap)
    x[solve] = xs
    slow = solve[~conv]
    if slow.size:
        x[slow] = _barrier_path(barrier, c, x0, slow, gap)
    return x, feasible, x.copy()


def _barrier_path(barrier, cost, x0, idx, gap):
    """The barrier (path-following) method: robust, slower; used where primal-dual stalls."""
    xs = x0.copy()
    tau = 1.0
    while barrier.n_constraints / tau >= gap:
        _newton_center(barrier, xs, cost, tau, idx)
        tau *= 12.0
    _newton_center(barrier, xs, cost, tau, idx)
    return xs[idx]


# ============================================================ cvxpy GP (compiled once)
def _gp_constraints(cp, f, sens, act, limit):
    """The GP constraints for one frequency; ``sens[c]`` ``(ny, ny)`` and ``act[c]`` ``(nu*nu, ny)``
    positive Parameters (or constants): sensor ``M_kl = sens[k, l] f_l``, actuator
    ``M_kl = act[k*nu + l, :] @ f``."""
    cons = []
    ny = f.shape[0]
    for s_par, a_par in zip(sens, act, strict=True):
        for i in range(ny):                                    # sensor loops
            o = [k for k in range(ny) if k != i]
            if not o:
                cons.append(s_par[i, i] * f[i] <= limit)
                continue
            x = cp.Variable(len(o), pos=True)
            fx = cp.multiply(f[o], x)
            cons.append(s_par[o, :][:, o] @ fx + s_par[o, i] * f[i] <= x)
            cons.append(s_par[i, i] * f[i] + s_par[i, o] @ fx <= limit)
        nu = int(round(np.sqrt(a_par.shape[0])))
        for i in range(nu):                                    # actuator loops
            o = [k for k in range(nu) if k != i]
            if not o:
                cons.append(a_par[i * nu + i, :] @ f <= limit)
                continue
            x = cp.Variable(len(o), pos=True)
            fxs = [f * x[p] for p in range(len(o))]
            rows = []
            for k in o:
                terms = [a_par[k * nu + i, :] @ f] + [a_par[k * nu + l, :] @ fxs[p] for p, l in enumerate(o)]
                rows.append(cp.sum(cp.hstack(terms)))
            cons.append(cp.hstack(rows) <= x)
            terms = [a_par[i * nu + i, :] @ f] + [a_par[i * nu + l, :] @ fxs[p] for p, l in enumerate(o)]
            cons.append(cp.sum(cp.hstack(terms)) <= limit)
    return cons


def _actuator_tensor(controller_gain, plant_gain):
    """``T[..., k*nu + l, j] = |C_kj| |P_jl|`` so that ``M_kl = T[k*nu+l] @ f``."""
    t = controller_gain[..., :, None, :] * np.swapaxes(plant_gain, -1, -2)[..., None, :, :]
    return t.reshape(t.shape[:-3] + (-1, t.shape[-1]))


class GPModel:
    """The per-frequency GP in cvxpy (``gp=True``, Clarabel), compiled once with Parameters.

    One problem for all configurations of one frequency; :meth:`solve` sets the
    Parameters (loop coefficient magnitudes, weights) and re-solves, reusing
    cvxpy's cached DPP reduction.
    """

    def __init__(self, problem: EnvelopeProblem, **solver_opts):
        import cvxpy as cp

        nc, ny, nu = problem.sensor_gain.shape[1], problem.n_sensors, len(problem.actuators)
        self.problem = problem
        self.f = cp.Variable(ny, pos=True, name="f")
        self.sens = [cp.Parameter((ny, ny), pos=True) for _ in range(nc)]
        self.act = [cp.Parameter((nu * nu, ny), pos=True) for _ in range(nc)]
        self.w = [cp.Parameter(pos=True) for _ in range(ny)]
        cons = _gp_constraints(cp, self.f, self.sens, self.act, problem.limit)
        cons += [self.f <= 1.0, self.f >= 10.0 ** (problem.min_gain_db / 20.0)]
        obj = cp.Minimize(cp.prod(cp.hstack([cp.power(1 / self.f[j], self.w[j]) for j in range(ny)])))
        self.cvx = cp.Problem(obj, cons)
        if not self.cvx.is_dgp(dpp=True):
            raise RuntimeError("envelope GP is not DPP-DGP")    # a programming error, not user input
        self.tensor = _actuator_tensor(problem.controller_gain, problem.plant_gain)
        self.solver_opts = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, **solver_opts}

    def solve(self, k: int, weights) -> tuple[np.ndarray, str]:
        """Solve in-band frequency ``k`` with ``weights [ny]``; returns ``(ln f [ny], status)``."""
        w = _effective_weights(weights, self.problem.n_sensors)
        for c in range(len(self.sens)):
            self.sens[c].value = self.problem.sensor_gain[k, c]
            self.act[c].value = self.tensor[k, c]
        for j, p in enumerate(self.w):
            p.value = float(w[j])
        import cvxpy as cp

        status = "solver_error"
        # Clarabel occasionally stalls on these exponential-cone programs with its default
        # step fraction 0.99; a shorter step (then looser tolerances) gets through.
        for extra in ({}, {"max_step_fraction": 0.9}, {"max_step_fraction": 0.8, "tol_gap_abs": 1e-8,
                                                         "tol_gap_rel": 1e-8, "tol_feas": 1e-8}):
            try:
                self.cvx.solve(gp=True, solver="CLARABEL", **{**self.solver_opts, **extra})
            except cp.error.SolverError:
                continue
            status = self.cvx.status
            if status == "optimal":
                break
        if status not in ("optimal", "optimal_inaccurate"):
            return np.full(self.problem.n_sensors, np.nan), status
        return np.log(np.minimum(self.f.value, 1.0)), status


def _effective_weights(weights, n) -> np.ndarray:
    w = np.asarray(weights, float)
    if w.shape != (n,):
        raise ValidationError(f"weights: need {n} values (one per sensor path), got {w.size}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise ValidationError(f"weights: must be finite, >= 0 and not all 0, got {list(w)}")
    w = w / w.max()
    return np.maximum(w, TIE_WEIGHT)


# ============================================================ allocations
def solve_weighted(problem: EnvelopeProblem, weights, solver: str = "fast", index=None):
    """Per-frequency weighted allocation: minimise ``sum_j w_j * attenuation_j [dB]``.

    ``weights [ny]`` (the same at every frequency) or ``[nb, ny]``.  ``solver``
    "fast" (batched barrier) or "cvxpy" (:class:`GPModel`, frequency by
    frequency).  Returns ``(x [nb, ny] = ln f, feasible [nb])`` over the in-band
    frequencies (or ``index`` of them).
    """
    sub = problem if index is None else problem.subset(index)
    nb, ny = sub.sensor_gain.shape[0], sub.n_sensors
    w = np.asarray(weights, float)
    if w.ndim == 1:
        w = np.broadcast_to(_effective_weights(w, ny), (nb, ny))
    else:
        if w.shape != (nb, ny):
            raise ValidationError(f"weights: shape {w.shape}, expected ({nb}, {ny})")
        w = np.stack([_effective_weights(row, ny) for row in w])
    if solver == "fast":
        x, feasible, _ = _solve_fast(sub, -w)
        return x, feasible
    if solver == "cvxpy":
        model = GPModel(sub)
        x = np.empty((nb, ny))
        feasible = np.ones(nb, bool)
        for k in range(nb):
            x[k], status = model.solve(k, w[k])
            feasible[k] = status in ("optimal", "optimal_inaccurate")
            if not feasible[k]:
                x[k] = sub.x_min
        return x, feasible
    raise ValidationError(f"solver: must be 'fast' or 'cvxpy', got {solver!r}")


def _full_grid(problem, x_band):
    x = np.zeros((problem.frequency_hz.size, problem.n_sensors))
    x[problem.in_band] = x_band
    return x


def _lags_deg(problem, x_band) -> np.ndarray:
    """Bode lag (deg) of every path at the crossover for in-band ``ln f`` (0 dB elsewhere)."""
    return np.degrees(-(problem.band_kernel @ x_band))


def _need_lag_kernel(problem, what):
    a = problem.band_kernel
    if np.any(a <= 0):
        f0 = problem.band_frequency_hz[np.argmax(a <= 0)]
        raise ValidationError(f"{what}: the band must lie above the crossover ({problem.crossover_hz:g} Hz); "
                              f"attenuation at {f0:g} Hz would give phase lead, not lag")
    return a


def weighted_envelopes(problem: EnvelopeProblem, weights, solver: str = "fast") -> EnvelopeResult:
    """Seed 001 III.A.1: the same weights at every frequency."""
    x, feasible = solve_weighted(problem, weights, solver)
    return _result(problem, x, feasible, "weighted", np.asarray(weights, float))


def variable_weight_envelopes(problem: EnvelopeProblem, gains=None, *, sequential: bool = False,
                              tol: float = 1e-9, max_iter: int = 200) -> EnvelopeResult:
    """Seed 001 III.A.2: weights ``exp(W_j * Phi_{k-1,j})`` from the partial lags below ``f_k``.

    ``Phi_{k-1,j} = sum_{k'<k} a_k' (-ln f_jk')`` (radians) is the Bode lag at the
    crossover of path j's envelope built from the frequencies below ``f_k`` with
    no attenuation above; the objective at ``f_k`` is ``sum_j exp(W_j Phi_{k-1,j})
    * a_k * (-ln f_jk)``, its incremental lag weighted.  ``gains`` is ``W``
    (default all 1).

    The recursion is sequential in frequency.  ``sequential=True`` solves it
    literally, one frequency after the other; the default solves ALL frequencies
    at once with the previous iterate's partial lags (Jacobi iteration, batched),
    repeating until the weights stop changing.  The fixed point of the Jacobi map
    satisfies exactly the sequential equations (frequency k depends only on
    frequencies below it), so both give the same envelopes.
    """
    a = _need_lag_kernel(problem, "variable weights")
    ny = problem.n_sensors
    wv = np.ones(ny) if gains is None else np.asarray(gains, float)
    if wv.shape != (ny,) or not np.all(np.isfinite(wv)):
        raise ValidationError(f"variable weights: need {ny} finite gains W, got {list(np.ravel(wv))}")
    nb = problem.sensor_gain.shape[0]

    def weights_from(x):
        contrib = a[:, None] * (-x)                              # [nb, ny] rad
        partial = np.cumsum(contrib, axis=0) - contrib           # Phi_{k-1}: lower frequencies only
        w = np.exp(wv[None, :] * partial)
        return w / w.max(axis=1, keepdims=True)

    if sequential:
        x = np.zeros((nb, ny))
        feasible = np.ones(nb, bool)
        for k in range(nb):
            w = weights_from(x)[k]
            xk, fk, _ = _solve_fast(problem.subset([k]), -w[None, :])
            x[k], feasible[k] = xk[0], fk[0]
        return _result(problem, x, feasible, "variable-weights", wv)
    x, feasible, mid = _solve_fast(problem, -np.ones((nb, ny)))
    w = weights_from(x)
    for _ in range(max_iter):
        x, feasible, _ = _solve_fast(problem, -w, warm=mid)
        w_new = weights_from(x)
        change = np.max(np.abs(w_new - w))
        w = w_new
        if change < tol:
            break
    return _result(problem, x, feasible, "variable-weights", wv)


def _minimax_fast(problem: EnvelopeProblem, gap=1e-8, max_iter=400):
    """Minimise ``max_j lag_j`` over all in-band frequencies at once (batched barrier, coupled).

    Variables ``x [nb, ny]`` and ``t``; barrier ``tau t - sum_j ln(t - lag_j(x)) +
    sum_k barrier_k(x_k)``.  The Hessian is block diagonal (one ``ny x ny`` block per
    frequency) plus ``ny`` rank-one terms from the lag constraints; the Newton
    step is solved exactly by block elimination (an ``(ny+1)``-square system).
    Returns ``(x, feasible, lambda)`` with the multipliers ``lambda`` (sum 1).
    """
    a_all = _need_lag_kernel(problem, "minimax")
    barrier = _Barrier(problem)
    nb, m = barrier.k, barrier.m
    x = np.zeros((nb, m))
    zero_ok = barrier.feasible(np.zeros((nb, m)), strict=False)
    x0, feasible = barrier.start()
    x[~feasible] = problem.x_min
    idx = np.flatnonzero(feasible & ~zero_ok)
    a = a_all[idx]
    fixed = -(a_all @ x)                                 # lag of the frequencies not optimised (rad)
    if idx.size == 0:
        return x, feasible, np.full(m, 1.0 / m)
    xs = x0[idx].copy()

    def lag(xv):
        return fixed - a @ xv

    t = float(np.max(lag(xs))) + 0.1
    n_total = idx.size * barrier.n_constraints + m
    tau = 1.0
    for _outer in range(60):
        for _it in range(max_iter):
            val_b, g, h = barrier.evaluate(xs, idx)
            s = t - lag(xs)
            val = tau * t - np.sum(np.log(s)) + np.sum(val_b)
            gx = g - a[:, None] / s[None, :]
            gt = tau - np.sum(1.0 / s)
            hinv_g = np.linalg.solve(h, gx[..., None])[..., 0]             # [K, m]
            hinv = np.linalg.inv(h)                                        # [K, m, m]
            b = -np.einsum("k,kj->j", a, hinv_g)
            q_mat = np.einsum("k,kij->ij", a ** 2, hinv)
            sys = np.zeros((m + 1, m + 1))
            sys[:m, :m] = np.diag(s ** 2) + q_mat
            sys[:m, m] = -1.0
            sys[m, :m] = 1.0
            sol = np.linalg.solve(sys, np.concatenate([b, [-gt]]))
            q, dt = sol[:m], sol[m]
            dx = -hinv_g - a[:, None] * np.einsum("kij,j->ki", hinv, q)
            dec = -(np.sum(gx * dx) + gt * dt)
            if dec / 2 <= 1e-10:
                break
            step = 1.0
            for _ls in range(80):
                xt, tt = xs + step * dx, t + step * dt
                st = tt - lag(xt)
                if np.all(st > 0):
                    vb = barrier.evaluate(xt, idx, order=0)[0]
                    vt = tau * tt - np.sum(np.log(st)) + np.sum(vb)
                    if vt <= val - 0.25 * step * dec:
                        break
                step *= 0.5
            else:
                break
            xs, t = xt, tt
        if n_total / tau < gap:
            break
        tau *= 10.0
    x[idx] = xs
    s = t - lag(xs)
    lam = (1.0 / s) / np.sum(1.0 / s)
    return x, feasible, lam


def _minimax_dual(problem: EnvelopeProblem, tol_deg: float, max_iter: int):
    """Minimax by its dual: ``max over the simplex of D(lambda) = min_x lambda . lag(x)``.

    ``D(lambda)`` is the lambda-weighted allocation (a weighted sum of lags is the
    seed's weighted sum of dB attenuations, the kernel ``a_k > 0`` factoring out
    of each frequency), and ``lag(x*(lambda))`` is its gradient.  The update
    ``lambda_j <- lambda_j (lag_j / D)^p`` equalises the lags on the support;
    every iterate brackets the optimum, ``D(lambda) <= min max lag <= max_j
    lag_j(x*(lambda))``, so the stopping gap is a certificate.  Returns ``(x,
    feasible, lambda, gap_deg)`` for the best iterate.
    """
    ny = problem.n_sensors
    lam = np.full(ny, 1.0 / ny)
    best = None
    lower = -np.inf
    power = 2.0
    warm = None
    for _ in range(max_iter):
        w = _effective_weights(lam, ny)
        w = w / w.sum()
        x, feasible, warm = _solve_fast(problem, -np.broadcast_to(w, (problem.sensor_gain.shape[0], ny)),
                                        warm=warm)
        lag = _lags_deg(problem, x)
        dual = float(w @ lag)                              # D(lambda): a lower bound on the optimum
        lower = max(lower, dual)
        if best is None or lag.max() < best[0]:
            best = (float(lag.max()), x, feasible, w)
        elif lag.max() > best[0] + tol_deg:
            power *= 0.5                                   # overshoot: shorter steps
        if best[0] - lower <= tol_deg:
            break
        lam = w * (np.maximum(lag, 1e-12) / max(dual, 1e-12)) ** power
        lam /= lam.sum()
    best = best + (best[0] - lower,)
    return best[1], best[2], best[3], best[4]


def minimax_envelopes(problem: EnvelopeProblem, *, method: str = "dual", tol_deg: float = 0.005,
                      max_iter: int = 60) -> EnvelopeResult:
    """Beyond the seed: the allocation minimising the largest Bode lag over the sensor paths.

    One convex program over all in-band frequencies (the lags are linear in
    ``ln f``; the per-frequency constraints are the GP's).  Its value is no larger
    than that of any other feasible allocation, in particular the variable-weight
    heuristic of seed 001.  ``method="dual"`` (default) solves it through its
    dual (a few batched weighted solves, certified to ``tol_deg``);
    ``method="coupled"`` by a primal barrier method over all frequencies at once
    (exact, slower).  The result's ``weights`` are the multipliers ``lambda*``:
    the constant weights whose weighted allocation it is.
    """
    if method == "dual":
        _need_lag_kernel(problem, "minimax")
        x, feasible, lam, gap = _minimax_dual(problem, tol_deg, max_iter)
    elif method == "coupled":
        x, feasible, lam = _minimax_fast(problem)
        gap = 0.0
    else:
        raise ValidationError(f"minimax method: must be 'dual' or 'coupled', got {method!r}")
    res = _result(problem, x, feasible, "minimax", lam)
    res.optimality_gap_deg = gap
    return res


def minimax_cvxpy(problem: EnvelopeProblem, **solver_opts) -> tuple[np.ndarray, float]:
    """The minimax program posed directly in cvxpy (``gp=True``, Clarabel), for a cross-check.

    All in-band frequencies in one GP: ``minimize T`` subject to ``T >= prod_k
    f_jk^-a_k`` (that is ``T >= exp(lag_j)``) and every frequency's constraints.
    Its size grows with the grid (about 1,000 exponential cones a frequency for
    5 sensors x 3 actuators x 5 configurations): use a coarse grid.  Returns
    ``(x [nb, ny], max lag deg)``.
    """
    import cvxpy as cp

    a = _need_lag_kernel(problem, "minimax")
    nb, ny = problem.sensor_gain.shape[0], problem.n_sensors
    tensor = _actuator_tensor(problem.controller_gain, problem.plant_gain)
    fv = cp.Variable((nb, ny), pos=True)
    cons = [fv <= 1.0, fv >= 10.0 ** (problem.min_gain_db / 20.0)]
    for k in range(nb):
        cons += _gp_constraints(cp, fv[k], [cp.Constant(s) for s in problem.sensor_gain[k]],
                                [cp.Constant(t) for t in tensor[k]], problem.limit)
    big_t = cp.Variable(pos=True)
    for j in range(ny):
        cons.append(cp.prod(cp.hstack([cp.power(1 / fv[k, j], float(a[k])) for k in range(nb)])) <= big_t)
    prob = cp.Problem(cp.Minimize(big_t), cons)
    opts = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, **solver_opts}
    prob.solve(gp=True, solver="CLARABEL", **opts)
    if fv.value is None:
        raise ValidationError(f"minimax_cvxpy: Clarabel returned {prob.status}")
    x = np.log(np.minimum(fv.value, 1.0))
    return x, float(np.degrees(np.log(big_t.value)))


# ============================================================ results
@dataclass(frozen=True)
class PhaseRow:
    """One row of the seed's Table 1: a cost function and the lag it gives each path."""

    label: str
    weights: tuple[float, ...]
    phase_lag_deg: tuple[float, ...]


@dataclass
class EnvelopeResult:
    """Envelopes on the full grid, their Bode lags, and how they were obtained.

    ``max_gain_db [nf, ny]`` is the largest gain each sensor filter may have (<= 0
    dB; 0 outside the band); ``phase_lag_deg [ny]`` the Bode limit at
    ``crossover_hz``; ``worst_bound_db [nf]`` the largest bounded loop gain over
    loops and configurations at the envelope (<= -margin in the band);
    ``feasible [nf]`` False where even ``min_gain_db`` everywhere fails.
    """

    frequency_hz: np.ndarray
    outputs: tuple[str, ...]
    max_gain_db: np.ndarray
    phase_lag_deg: np.ndarray
    method: str
    weights: np.ndarray
    margin_db: float
    band_hz: tuple[float, float]
    crossover_hz: float
    min_gain_db: float
    configurations: tuple[str, ...]
    in_band: np.ndarray
    feasible: np.ndarray
    worst_bound_db: np.ndarray
    table: list[PhaseRow] = field(default_factory=list)
    source: str = ""
    optimality_gap_deg: float = 0.0

    @property
    def infeasible_hz(self) -> np.ndarray:
        return self.frequency_hz[~self.feasible]

    def table_text(self) -> str:
        """The phase table in the layout of seed 001, Table 1."""
        names = list(self.outputs)
        wcol = max(24, max((len(_fmt_weights(r.weights)) for r in self.table), default=0) + 2)
        lcol = max(20, max((len(r.label) for r in self.table), default=0) + 2)
        head = f"{'Cost function':<{lcol}}{'Weights':<{wcol}}" + "".join(f"{n:>10}" for n in names)
        lines = [f"Phase lag (deg) at {self.crossover_hz:g} Hz in each sensor path from Bode's integral "
                 f"(margin {self.margin_db:g} dB, band {self.band_hz[0]:g}-{self.band_hz[1]:g} Hz)", head,
                 "-" * len(head)]
        for r in self.table:
            lines.append(f"{r.label:<{lcol}}{_fmt_weights(r.weights):<{wcol}}"
                         + "".join(f"{v:10.3f}" for v in r.phase_lag_deg))
        return "\n".join(lines) + "\n"

    def table_csv(self) -> str:
        buf = io.StringIO()
        wr = csv.writer(buf, lineterminator="\n")
        wr.writerow(["cost_function", "weights"] + [f"phase_lag_deg_{n}" for n in self.outputs])
        for r in self.table:
            wr.writerow([r.label, _fmt_weights(r.weights)] + [f"{v:.6f}" for v in r.phase_lag_deg])
        return buf.getvalue()

    def envelopes_csv(self) -> str:
        buf = io.StringIO()
        wr = csv.writer(buf, lineterminator="\n")
        wr.writerow(["frequency_hz"] + [f"max_gain_db_{n}" for n in self.outputs] + ["in_band", "feasible",
                                                                                       "worst_bound_db"])
        for k in range(self.frequency_hz.size):
            wr.writerow([f"{self.frequency_hz[k]:.9g}"] + [f"{v:.6f}" for v in self.max_gain_db[k]]
                        + [int(self.in_band[k]), int(self.feasible[k]), f"{self.worst_bound_db[k]:.6f}"])
        return buf.getvalue()

    def save(self, out_dir) -> list[Path]:
        """Write ``envelopes.h5``, ``envelopes.csv``, ``phase_table.csv`` and ``phase_table.txt``."""
        import h5py

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        h5_path = out / "envelopes.h5"
        with atomic_path(h5_path, suffix=".h5") as tmp:
            with h5py.File(tmp, "w") as h5:
                h5.attrs["format"] = _FORMAT
                h5.attrs["version"] = 1
                h5.attrs["formulation"] = FORMULATION
                h5.attrs["method"] = self.method
                h5.attrs["weights"] = np.asarray(self.weights, float)
                h5.attrs["margin_db"] = self.margin_db
                h5.attrs["band_hz"] = np.asarray(self.band_hz, float)
                h5.attrs["crossover_hz"] = self.crossover_hz
                h5.attrs["min_gain_db"] = self.min_gain_db
                h5.attrs["configurations"] = np.array(self.configurations, dtype=object)
                h5.attrs["source"] = self.source
                h5.attrs["infeasible_hz"] = np.asarray(self.infeasible_hz, float)
                h5.attrs["phase_table"] = self.table_text()
                h5.create_dataset("frequency_hz", data=np.asarray(self.frequency_hz, float))
                h5.create_dataset("outputs", data=np.array(self.outputs, dtype=object),
                                  dtype=h5py.string_dtype("utf-8"))
                h5.create_dataset("max_gain_db", data=np.asarray(self.max_gain_db, float))
                h5.create_dataset("phase_lag_deg", data=np.asarray(self.phase_lag_deg, float))
        files = [h5_path]
        for name, text in (("envelopes.csv", self.envelopes_csv()), ("phase_table.csv", self.table_csv()),
                           ("phase_table.txt", FORMULATION + "\n" + self.table_text())):
            atomic_write_text(out / name, text)
            files.append(out / name)
        return files


def _fmt_weights(w) -> str:
    return "[" + " ".join(f"{v:.3g}" for v in w) + "]"


def _result(problem: EnvelopeProblem, x_band, feasible_band, method, weights) -> EnvelopeResult:
    x = _full_grid(problem, x_band)
    gain_db = x * (20.0 / np.log(10.0))
    lags = _lags_deg(problem, x_band)
    sb, ab = loop_gain_bounds(problem, np.exp(x_band))
    worst = np.full(problem.frequency_hz.size, -np.inf)
    with np.errstate(divide="ignore"):
        worst[problem.in_band] = 20 * np.log10(np.maximum(sb.max(axis=(1, 2)), ab.max(axis=(1, 2))))
    feasible = np.ones(problem.frequency_hz.size, bool)
    feasible[problem.in_band] = feasible_band
    label = {"weighted": "Output: weighted", "variable-weights": "Output: variable weights",
             "minimax": "Output: minimax (multipliers)"}[method]
    return EnvelopeResult(problem.frequency_hz.copy(), tuple(problem.sensors), gain_db, lags, method,
                          np.asarray(weights, float), problem.margin_db, problem.band_hz, problem.crossover_hz,
                          problem.min_gain_db, problem.configurations, problem.in_band.copy(), feasible, worst,
                          [PhaseRow(label, tuple(float(v) for v in weights), tuple(float(v) for v in lags))],
                          problem.source)


def phase_table(problem: EnvelopeProblem, rows=None) -> list[PhaseRow]:
    """Rows of seed 001 Table 1 (item A): weights -> Bode lag per sensor path.

    ``rows`` is a list of weight vectors; the default is one path at a time
    (``[1 0 0 0 0]``, ...: the least lag that path can have, items A.1-A.2) and
    all ones (item A.3).
    """
    ny = problem.n_sensors
    if rows is None:
        rows = [np.eye(ny)[j] for j in range(ny)] + [np.ones(ny)]
    out = []
    for w in rows:
        x, _ = solve_weighted(problem, w)
        out.append(PhaseRow("Weighted attenuation", tuple(float(v) for v in w),
                            tuple(float(v) for v in _lags_deg(problem, x))))
    return out


def read_envelopes(path) -> EnvelopeResult:
    """Read an ``envelopes.h5`` written by :meth:`EnvelopeResult.save` (e.g. for Step 2)."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "", "no such file")
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise InputFileError(path, "", f"not a readable HDF5 file ({exc})") from None
    with h5:
        fmt = h5.attrs.get("format", "")
        fmt = fmt.decode() if isinstance(fmt, bytes) else str(fmt)
        if fmt != _FORMAT:
            raise InputFileError(path, "/ attrs.format", f"must be {_FORMAT!r}, got {fmt!r}")
        for name in ("frequency_hz", "outputs", "max_gain_db", "phase_lag_deg"):
            if name not in h5:
                raise InputFileError(path, f"/{name}", "missing required dataset")
        try:
            f = as_frequency_hz(h5["frequency_hz"][()])
        except ValidationError as exc:
            raise InputFileError(path, "/frequency_hz", str(exc)) from None
        outputs = tuple(v.decode() if isinstance(v, bytes) else str(v) for v in h5["outputs"][()])
        g = np.asarray(h5["max_gain_db"][()], float)
        if g.shape != (f.size, len(outputs)):
            raise InputFileError(path, "/max_gain_db", f"has shape {g.shape}, expected {(f.size, len(outputs))}")
        if not np.all(np.isfinite(g)) or np.any(g > 1e-9):
            raise InputFileError(path, "/max_gain_db", "must be finite and <= 0 dB")
        lag = np.asarray(h5["phase_lag_deg"][()], float)
        if lag.shape != (len(outputs),):
            raise InputFileError(path, "/phase_lag_deg", f"has shape {lag.shape}, expected {(len(outputs),)}")
        at = h5.attrs
        band = tuple(float(v) for v in at.get("band_hz", (f[0], f[-1])))
        in_band = (f >= band[0]) & (f <= band[1])
        infeasible = np.asarray(at.get("infeasible_hz", []), float)
        feasible = ~np.isin(f, infeasible)
        cfgs = tuple(v.decode() if isinstance(v, bytes) else str(v)
                     for v in np.atleast_1d(at.get("configurations", [])))
        method = at.get("method", "")
        return EnvelopeResult(f, outputs, g, lag, method.decode() if isinstance(method, bytes) else str(method),
                              np.asarray(at.get("weights", np.ones(len(outputs))), float),
                              float(at.get("margin_db", np.nan)), band, float(at.get("crossover_hz", np.nan)),
                              float(at.get("min_gain_db", np.nan)), cfgs, in_band, feasible,
                              np.full(f.size, np.nan), [], str(path))
