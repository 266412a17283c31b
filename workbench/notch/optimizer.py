"""The notch designer's optimiser: exchange method with SLSQP steps and Levenberg-Marquardt restoration.

:func:`_optimise` runs one start (see :mod:`workbench.notch.design` for the algorithm):
:func:`_slsqp` solves on the active set (least lag, or in phase 1 the least largest violation)
in a trust region, :func:`_restore` projects an infeasible point back inside the design limits.
Package-internal.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from workbench.notch.problem import _ActiveSet, _Constraints, _PathProblem
from workbench.notch.sections import DB_PER_NEPER

_TRUST = np.array([0.2, 0.2, 0.7, 1.0])   # trust-region half-widths of [ln wn, ln wd, ln zd, u] at radius 1
_PHASE1_LAG_WEIGHT = 1e-2  # dB of violation per degree of lag in phase 1


def _slsqp(prob: _PathProblem, act: _ActiveSet, theta0, *, phase1: bool, radius: float, analytic: bool = True):
    """One SLSQP solve on the active set: minimise the lag (or, in phase 1, the largest violation ``t``).

    The box ``theta0 +- radius * _TRUST`` (a trust region) keeps the step where the
    constraints off the active set are still met, as the exchange method needs.
    """
    spec, n = prob.spec, prob.n
    con = _Constraints(prob, act)
    box = np.array(prob.bounds()).reshape(n, 4, 2)
    lo = np.maximum(box[..., 0], theta0 - radius * _TRUST).ravel()
    hi = np.minimum(box[..., 1], theta0 + radius * _TRUST).ravel()
    bounds = list(zip(lo, hi, strict=True))
    if phase1:
        t0 = max(float(-con(theta0)[0].min()), 0.0) + 0.1
        z0 = np.concatenate([theta0.ravel(), [t0]])
        bnds = bounds + [(-0.05, None)]

        def fun(z):  # the largest violation, plus a little lag so that phase 1 heads somewhere useful
            lag, g_lag = prob.lag(z[:-1].reshape(n, 4))
            g = np.concatenate([_PHASE1_LAG_WEIGHT * g_lag.ravel(), [1.0]])
            return z[-1] + _PHASE1_LAG_WEIGHT * lag, g

        def cons(z):
            return con(z[:-1].reshape(n, 4))[0] + z[-1]

        def cons_jac(z):
            jm = con(z[:-1].reshape(n, 4))[1]
            return np.hstack([jm, np.ones((jm.shape[0], 1))])
    else:
        z0 = theta0.ravel().copy()
        bnds = bounds

        def fun(z):
            lag, g = prob.lag(z.reshape(n, 4))
            return lag, g.ravel()

        def cons(z):
            return con(z.reshape(n, 4))[0]

        def cons_jac(z):
            return con(z.reshape(n, 4))[1]

    opts = {"maxiter": spec.max_iter // 2 if phase1 else spec.max_iter, "ftol": spec.ftol}
    if analytic:
        res = minimize(fun, z0, jac=True, method="SLSQP", bounds=bnds,
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}], options=opts)
    else:  # benchmark baseline: the same problem with finite-difference gradients
        res = minimize(lambda z: fun(z)[0], z0, method="SLSQP", bounds=bnds,
                       constraints=[{"type": "ineq", "fun": cons}], options=opts)
    z = res.x[:-1] if phase1 else res.x
    return prob.clip(z.reshape(n, 4)), int(res.nit)


def _restore(prob: _PathProblem, theta0, margin_db: float = 0.02, max_iter: int = 40, analytic: bool = True):
    """Feasibility restoration: Levenberg-Marquardt on the hinged violations over the whole grid.

    Minimises ``sum max(0, c_i + margin_db)^2`` (dB^2) over every condition at every
    point of the current grid (cascade against its upper limit, each section
    against the bounce-back limit, the passband floor, the analog asymptotes).
    Each step solves the damped normal equations of the violated rows only
    (Marquardt column scaling, steps projected on the bounds), so it costs a
    ``4N x 4N`` solve, not a factorisation of the whole grid.  A zero residual is
    a point strictly inside the design limits near ``theta0``; much cheaper than
    a minimax phase 1 on an exchange set.  ``analytic=False`` (benchmark
    baseline) builds the Jacobian by forward differences.
    """
    spec, n = prob.spec, prob.n
    ip = np.flatnonzero(prob.passband)
    analog = np.flatnonzero(~prob.digital)
    box = np.array(prob.bounds()).reshape(n, 4, 2)
    lo, hi = box[..., 0].ravel() + 1e-9, box[..., 1].ravel() - 1e-9

    def values(z):
        th = z.reshape(n, 4)
        sec_db, _ = prob.gains(th)
        casc = sec_db.sum(axis=0)
        c = [casc - prob.upper_db, (sec_db - prob.section_limit_db).ravel(), -spec.passband_ripple_db - casc[ip]]
        if analog.size:
            hf = 2 * DB_PER_NEPER * (th[analog, 1] - th[analog, 0])
            c.append(np.concatenate([hf - prob.section_limit_db, [hf.sum() - spec.max_gain_db]]))
        return np.concatenate(c) + margin_db

    def jacobian(z, rows):
        """Rows ``rows`` of d c / d theta, analytic (or forward differences)."""
        if not analytic:
            c0 = values(z)[rows]
            out = np.empty((rows.size, z.size))
            for j in range(z.size):
                zz = z.copy()
                zz[j] += 1e-7
                out[:, j] = (values(zz)[rows] - c0) / 1e-7
            return out
        th = z.reshape(n, 4)
        m = prob.grid.size
        r = rows
        k = r < m
        k2 = (r >= m) & (r < m + n * m)                                 # section rows (section, point)
        sec, pt = np.divmod(r[k2] - m, m)
        k3 = (r >= m + n * m) & (r < m + n * m + ip.size)
        p1, p3 = r[k], ip[r[k3] - m - n * m]
        if prob.compiled:   # the gradients at the rows' points only (the kernel is pointwise: the same values)
            pts, inv = np.unique(np.concatenate([p1, pt, p3]), return_inverse=True)
            _, d_db = prob.gains(th, pts, derivatives=True)
            p1, pt, p3 = inv[:p1.size], inv[p1.size:p1.size + pt.size], inv[p1.size + pt.size:]
        else:
            _, d_db = prob.gains(th, derivatives=True)
        jc = d_db.transpose(2, 0, 1).reshape(-1, 4 * n)                # d casc / d theta
        out = np.zeros((rows.size, 4 * n))
        out[k] = jc[p1]
        blk = np.zeros((sec.size, n, 4))
        blk[np.arange(sec.size), sec] = d_db[sec, :, pt]
        out[k2] = blk.reshape(-1, 4 * n)
        out[k3] = -jc[p3]
        k4 = r >= m + n * m + ip.size                                   # analog asymptotes (linear)
        if k4.any():
            lin = np.zeros((analog.size + 1, n, 4))
            lin[np.arange(analog.size), analog, 0] = -2 * DB_PER_NEPER
            lin[np.arange(analog.size), analog, 1] = 2 * DB_PER_NEPER
            lin[-1, analog, 0] = -2 * DB_PER_NEPER
            lin[-1, analog, 1] = 2 * DB_PER_NEPER
            out[k4] = lin.reshape(-1, 4 * n)[r[k4] - m - n * m - ip.size]
        return out

    z = np.clip(np.asarray(theta0, float).ravel(), lo, hi)
    c = values(z)
    phi = float(np.sum(np.maximum(c, 0.0) ** 2))
    lam, evals = 1e-3, 1
    for _ in range(max_iter):
        if phi <= 0.0:
            break
        rows = np.flatnonzero(c > 0)
        jm = jacobian(z, rows)
        jtj = jm.T @ jm
        g = jm.T @ c[rows]
        dscale = np.maximum(np.diag(jtj), 1e-12)
        improved = False
        for _ in range(8):
            try:
                step = -np.linalg.solve(jtj + lam * np.diag(dscale), g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            z_new = np.clip(z + step, lo, hi)
            c_new = values(z_new)
            evals += 1
            phi_new = float(np.sum(np.maximum(c_new, 0.0) ** 2))
            if phi_new < phi:
                z, c, phi, improved = z_new, c_new, phi_new, True
                lam = max(lam / 3.0, 1e-9)
                break
            lam *= 4.0
        if not improved:
            break
    return prob.clip(z.reshape(n, 4)), evals


def _optimise(prob: _PathProblem, theta0, analytic: bool = True, max_rounds: int | None = None):
    """Exchange method with a trust region: solve on the active set, verify on the dense grid, repeat.

    From an infeasible point, phase 1 (least largest violation) steps are taken
    while they reduce the violation verified on the dense grid.  From a
    verified-feasible point, a phase-2 (least lag) step is accepted only if it
    verifies feasible; otherwise the points it violated join the active set and
    the trust region shrinks.  Stops when the lag no longer improves (or after
    ``max_rounds``, default ``spec.max_rounds``).  Returns ``(theta, iterations)``.
    """
    run = _Run(prob, theta0, analytic)
    run.advance(prob.spec.max_rounds if max_rounds is None else max_rounds)
    return run.finish()


class _Run:
    """One start of :func:`_optimise`, resumable: :meth:`advance` runs more exchange rounds, :meth:`key`
    ranks the run as it stands, :meth:`finish` returns the result.

    ``_Run(p, t).advance(a).advance(b)`` is the same computation as ``advance(a + b)``: the
    designer's screening (successive halving, :mod:`workbench.notch.design`) continues the
    promising starts where they stand instead of running every start the same number of rounds.
    """

    def __init__(self, prob: _PathProblem, theta0, analytic: bool = True):
        spec = prob.spec
        self.prob, self.analytic = prob, analytic
        theta = prob.clip(np.array(theta0, float))
        self.act: _ActiveSet | None = None
        self.iters, self.radius, self.rounds = 0, 1.0, 0
        self.best, self.best_lag, self.stalls, self.accepted = None, math.inf, 0, False
        self.done = False
        prob.set_grid(prob.grid_with_sections(theta))
        if prob.max_violation(theta) > spec.tolerance_db:
            cand, it = _restore(prob, theta, analytic=analytic)
            self.iters += it
            prob.set_grid(prob.grid_with_sections(cand))
            if prob.max_violation(cand) < prob.max_violation(theta):
                theta = cand
        self.theta = theta
        self._key: tuple | None = None

    def advance(self, rounds: int) -> _Run:
        """Up to ``rounds`` more exchange rounds (none once the run has stopped)."""
        for _ in range(rounds):
            if self.done:
                break
            self.rounds += 1
            self._key = None
            if not self._round():
                self.done = True
        return self

    def key(self) -> tuple:
        """``(0, lag)`` when a verified-feasible point was reached (the best one), else ``(1, violation)``."""
        if self._key is None:
            if self.best is not None:
                self._key = (0, float(self.best_lag))
            else:
                prob = self.prob
                prob.set_grid(prob.grid_with_sections(self.theta))
                self._key = (1, float(prob.max_violation(self.theta)))
        return self._key

    def _round(self) -> bool:
        """One exchange round; False when the run stops."""
        prob, spec, analytic = self.prob, self.prob.spec, self.analytic
        theta, radius = self.theta, self.radius
        prob.set_grid(prob.grid_with_sections(theta))
        act = self.act = _ActiveSet(prob, theta, self.act)
        viol = prob.max_violation(theta)
        if viol > spec.tolerance_db:
            cand, it = _slsqp(prob, act, theta, phase1=True, radius=radius, analytic=analytic)
            self.iters += it
            prob.set_grid(prob.grid_with_sections(cand))
            if prob.max_violation(cand) < viol - 1e-6:
                self.theta, self.radius = cand, min(2 * radius, 1.0)
            else:
                self.act = _ActiveSet(prob, cand, act)
                self.radius = radius * 0.5
                if self.radius < 1e-3:
                    return False
            return True
        lag = prob.lag(theta)[0]
        if lag < self.best_lag:
            self.best, self.best_lag = theta, lag
        cand, it = _slsqp(prob, act, theta, phase1=False, radius=radius, analytic=analytic)
        self.iters += it
        prob.set_grid(prob.grid_with_sections(cand))
        if prob.max_violation(cand) <= spec.tolerance_db:
            cand_lag = prob.lag(cand)[0]
            self.stalls = self.stalls + 1 if cand_lag > self.best_lag - 1e-3 else 0
            self.radius = min(2 * radius, 1.0) if self.accepted else radius   # grow after two good steps
            self.theta, self.accepted = cand, True
            if cand_lag < self.best_lag:
                self.best, self.best_lag = cand, cand_lag
            return self.stalls < 2
        self.act = _ActiveSet(prob, cand, act)      # the violated points join the set
        # and the step is projected back on the feasible set (cheap), kept if it still gains
        fixed, it = _restore(prob, cand, margin_db=0.002, analytic=analytic)
        self.iters += it
        prob.set_grid(prob.grid_with_sections(fixed))
        if prob.max_violation(fixed) <= spec.tolerance_db:
            fixed_lag = prob.lag(fixed)[0]
            if fixed_lag < self.best_lag - 1e-4:
                self.theta, self.best, self.best_lag, self.stalls = fixed, fixed, fixed_lag, 0
                return True
        self.radius, self.accepted = 0.5 * radius, False   # retry from theta in a smaller region
        return self.radius >= 1e-3

    def finish(self):
        """``(theta, iterations)``: the best verified-feasible point (else the last), projected inside."""
        prob, spec = self.prob, self.prob.spec
        theta, iters = (self.theta if self.best is None else self.best), self.iters
        prob.set_grid(prob.grid_with_sections(theta))
        # last: back inside the design limits on the verification grid where the active set missed a few
        # thousandths of a dB (a cheap projection, no effect when already inside)
        if prob.max_violation(theta) <= spec.tolerance_db:
            inside, it = _restore(prob, theta, margin_db=0.0, analytic=self.analytic)
            prob.set_grid(prob.grid_with_sections(inside))
            if prob.max_violation(inside) <= prob.max_violation(theta) + 1e-9:
                theta, iters = inside, iters + it
            prob.set_grid(prob.grid_with_sections(theta))
        return theta, iters
