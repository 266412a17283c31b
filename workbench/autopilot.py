"""PD autopilot, the seed 000 Eq. 7 open loop, sampled-data closed loop, Eq. 9, gyro blending.

The autopilot of seed 000 section 3: ``delta_c = -(K_p H_att theta_m + K_d H_rat r_b)``
with the measured attitude ``theta_m``, the blended rate ``r_b = sum_k w_k r_k``
and attitude/rate filters ``H_att``, ``H_rat`` running at the autopilot rate.
Broken at the actuator command the loop is (Eq. 7)

    G_OL = K_p H_att G_att + K_d H_rat G_rat          (1 + G_OL convention)

where ``G_att``, ``G_rat`` are the plant responses from the command to the
sensors *as the computer sees them*.  For a digital autopilot (sample time
``T``) they are the exact discrete-time responses of the continuous vehicle
behind a zero-order hold and a loop delay ``tau = d T + eps`` (computation plus
sensor delay): with ``x[k+1] = Phi x[k] + Gamma0 u[k-d] + Gamma1 u[k-d-1]``
(modified z-transform), ``G(z) = C (zI - Phi)^-1 (Gamma0 + Gamma1 / z) z^-d``,
evaluated at ``z = exp(j 2 pi f T)`` up to the Nyquist frequency.  This is
exact for the sampled-data loop: aliasing of modes above Nyquist is included.
For an analog autopilot (``T = 0``), ``G(s) e^(-s tau)``.

Closed-loop stability is decided independently of the frequency response, from
the eigenvalues of the sampled-data closed loop (plant, past commands as delay
states, filter states).  The vehicle is usually aerodynamically unstable, so a
Nyquist count must include the open-loop unstable poles ``P``:
``Z = P - W`` with ``W`` the counter-clockwise encirclements of ``-1``.

Everything is batched over dispersion cases (a leading axis); the plant is
evaluated in modal form (``Phi = V e^(Lambda T) V^-1`` needs no matrix
exponential), with a dense fallback for ill-conditioned eigenvectors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.signal

from .errors import DesignError, ValidationError
from .filters import Filter
from .frequency_response import FrequencyResponse
from .grids import batch_pole_grid, default_band, s_plane
from .vehicle import FlightTime
from .vehicle_model import PlantMatrices, mode_coordinates, plant_matrices

__all__ = ["PDAutopilot", "LoopModel", "open_loop", "closed_loop_poles", "required_rate_filter",
           "BlendResult", "blend_rate_gyros", "filter_state_space"]

_COND_LIMIT = 1e8


# ------------------------------------------------------------------ autopilot
@dataclass(frozen=True)
class PDAutopilot:
    """PD autopilot of seed 000 Eq. 7.

    ``Kp`` rad/rad, ``Kd_s`` s; ``attitude_filter``/``rate_filter``: :class:`Filter`
    or None (unity).  For a digital autopilot (``sample_time_s > 0``) analog filter
    sections are discretized by Tustin at the autopilot rate; digital sections must
    run at that rate.  ``delay_s``: total loop delay (computation + sensor).
    """

    Kp: float
    Kd_s: float
    attitude_sensor: str
    rate_weights: dict
    attitude_filter: Filter | None = None
    rate_filter: Filter | None = None
    sample_time_s: float = 0.0
    delay_s: float = 0.0

    def __post_init__(self):
        t = float(self.sample_time_s)
        if not (math.isfinite(t) and t >= 0):
            raise ValidationError(f"PDAutopilot: sample_time_s must be >= 0, got {self.sample_time_s}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ValidationError(f"PDAutopilot: delay_s must be >= 0, got {self.delay_s}")
        for name in ("attitude_filter", "rate_filter"):
            object.__setattr__(self, name, _at_rate(getattr(self, name), t, name))

    @classmethod
    def from_flight_time(cls, ft: FlightTime, *, attitude_filter: Filter | None = None,
                         rate_filter: Filter | None = None, **changes) -> PDAutopilot:
        """The autopilot described by the vehicle file at this flight time.

        Filters named in the file (paths relative to it) are read unless given here.
        ``changes`` override fields (e.g. ``sample_time_s=0`` for the analog loop).
        """
        ap, dg = ft.autopilot, ft.digital
        base = Path(ft.source_path).parent if ft.source_path else Path(".")
        if attitude_filter is None and ap.attitude_filter:
            attitude_filter = _read_filter(base / ap.attitude_filter)
        if rate_filter is None and ap.rate_filter:
            rate_filter = _read_filter(base / ap.rate_filter)
        kw = dict(Kp=ap.Kp, Kd_s=ap.Kd_s, attitude_sensor=ap.attitude_sensor, rate_weights=dict(ap.rate_weights),
                  attitude_filter=attitude_filter, rate_filter=rate_filter, sample_time_s=dg.sample_time_s,
                  delay_s=dg.total_delay_s)
        kw.update(changes)
        return cls(**kw)

    @property
    def digital(self) -> bool:
        return self.sample_time_s > 0


def _read_filter(path):
    from .filter_json import read_filter
    return read_filter(path)


def _at_rate(filt: Filter | None, t: float, what: str) -> Filter | None:
    if filt is None:
        return None
    if t > 0:
        return filt.tustin(t) if any(s.domain == "s" for s in filt.sections) else _check_rate(filt, t, what)
    if any(s.domain == "z" for s in filt.sections):
        raise ValidationError(f"PDAutopilot: {what} has digital sections but the autopilot is analog "
                              "(sample_time_s = 0)")
    return filt


def _check_rate(filt: Filter, t: float, what: str) -> Filter:
    for s in filt.sections:
        if not np.isclose(s.sample_time_s, t, rtol=1e-9, atol=0):
            raise ValidationError(f"PDAutopilot: {what} runs at {s.sample_time_s} s, the autopilot at {t} s")
    return filt


def filter_state_space(filt: Filter | None):
    """A minimal-per-section realization ``(A, B, C, D)`` of a single-domain filter
    (sections in series); unity for None."""
    if filt is None:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    for s in filt.sections:
        num = np.trim_zeros(s.num, "f")
        a, b, c, d = scipy.signal.tf2ss(num if num.size else [0.0], s.den)
        a, b, c, d = (np.atleast_2d(m).astype(float) for m in (a, b, c, d))
        if a.size == 0:
            a, b, c = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
        # series: previous (A,B,C,D) then this section
        n1, n2 = A.shape[0], a.shape[0]
        A = np.block([[A, np.zeros((n1, n2))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    return A, B, C, D


# ----------------------------------------------------------------- loop model
def _observed_states(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """States that can reach the outputs (structurally): removes the drift
    position ``z``, unused gyros and attitude lags, whose poles the loop cannot see."""
    Anz = np.any(A != 0, axis=0)                  # A [nc, n, n]: A[i, j] != 0 -> state j drives state i
    obs = np.any(C != 0, axis=(0, 1))             # C [nc, 2, n]
    while True:
        new = obs | np.any(Anz[obs, :], axis=0)
        if np.array_equal(new, obs):
            return obs
        obs = new


@dataclass
class LoopModel:
    """The Eq. 7 open loop of ``nc`` cases (one vehicle or a dispersion), ready to evaluate.

    Modal data per case: continuous plant eigenvalues ``lam [nc, n]`` and, for
    the two loop outputs (attitude, blended rate), discrete residue vectors.
    ``evaluate(case, f)`` gives ``L`` at any (case, frequency) pairs; ``grid()``
    a mode-resolving grid per case.
    """

    ft: FlightTime
    autopilot: PDAutopilot
    plant: PlantMatrices
    keep: np.ndarray                # state mask used by the loop
    lam: np.ndarray                 # [nc, n] continuous eigenvalues
    vecs: np.ndarray                # [nc, n, n] eigenvectors (reduced state)
    cm: np.ndarray                  # [nc, 2, n] modal output rows C V (attitude, blended rate)
    g0: np.ndarray                  # [nc, n] modal input V^-1 Gamma0 (analog: V^-1 B)
    g1: np.ndarray                  # [nc, n] modal input V^-1 Gamma1 (fractional-delay part)
    r0: np.ndarray                  # [nc, 2, n] residues cm * g0 on 1/(x - p)
    r1: np.ndarray                  # [nc, 2, n] residues cm * g1 on 1/(x (x - p))
    poles: np.ndarray               # [nc, n] p = exp(lam T) (discrete) or lam (analog)
    whole_frames: np.ndarray        # [nc] d
    frac_delay_s: np.ndarray        # [nc] eps
    delay_s: np.ndarray             # [nc]
    Kp: np.ndarray                  # [nc]
    Kd: np.ndarray                  # [nc]
    dense: dict = field(default_factory=dict)   # case -> (Phi, G0, G1, C) or (A, B, C) for ill-conditioned cases

    # ------------------------------------------------------------- basics
    @property
    def nc(self) -> int:
        return self.lam.shape[0]

    @property
    def T(self) -> float:
        return self.autopilot.sample_time_s

    @property
    def digital(self) -> bool:
        return self.T > 0

    @property
    def nyquist_hz(self) -> float | None:
        return 0.5 / self.T if self.digital else None

    def _x(self, f):
        w = 2 * np.pi * np.asarray(f, float)
        return np.exp(1j * w * self.T) if self.digital else 1j * w

    # --------------------------------------------------------- evaluation
    def plant_response(self, case, f) -> np.ndarray:
        """``[G_att, G_rat]`` at (case, frequency) pairs -> ``[P, 2]`` (with ZOH and delay)."""
        case = np.asarray(case, int).ravel()
        f = np.asarray(f, float).ravel()
        out = np.empty((f.size, 2), complex)
        step = max(1, 2_000_000 // max(1, self.lam.shape[1]))
        for k in range(0, f.size, step):
            c, ff = case[k:k + step], f[k:k + step]
            x = self._x(ff)
            q = 1.0 / (x[:, None] - self.poles[c])                              # [P, n]
            g = np.einsum("pn,pon->po", q, self.r0[c])
            if self.digital:
                g += np.einsum("pn,pon->po", q, self.r1[c]) / x[:, None]
                g *= np.exp(-2j * np.pi * ff * self.T * self.whole_frames[c])[:, None]
            else:
                g *= np.exp(-x * self.delay_s[c])[:, None]
            out[k:k + step] = g
        for cc, data in self.dense.items():
            m = case == cc
            if m.any():
                out[m] = self._dense_response(cc, data, self._x(f[m]))
        return out

    def _dense_response(self, cc, data, x):
        if self.digital:
            Phi, G0, G1, C = data
            n = Phi.shape[0]
            rhs = np.broadcast_to(np.stack([G0, G1], -1), (x.size, n, 2))
            g = np.einsum("on,pnk->pok", C, np.linalg.solve(x[:, None, None] * np.eye(n) - Phi, rhs))
            return (g[..., 0] + g[..., 1] / x[:, None]) * np.exp(-np.log(x) * float(self.whole_frames[cc]))[:, None]
        A, B, C = data
        n = A.shape[0]
        sol = np.linalg.solve(x[:, None, None] * np.eye(n) - A, np.broadcast_to(B[:, None], (x.size, n, 1)))
        return (C @ sol)[..., 0] * np.exp(-x * self.delay_s[cc])[:, None]

    def filter_responses(self, f) -> tuple[np.ndarray, np.ndarray]:
        """``H_att(f)``, ``H_rat(f)`` (ones for no filter)."""
        ap = self.autopilot
        one = np.ones(np.shape(f), complex)
        return (ap.attitude_filter.response(f) if ap.attitude_filter else one,
                ap.rate_filter.response(f) if ap.rate_filter else one)

    def evaluate(self, case, f) -> np.ndarray:
        """Eq. 7 of seed 000: ``L = K_p H_att G_att + K_d H_rat G_rat`` at (case, f) pairs."""
        case = np.asarray(case, int)
        shape = np.shape(f)
        case = np.broadcast_to(case, shape).ravel()
        f = np.asarray(f, float).ravel()
        g = self.plant_response(case, f)
        ha, hr = self.filter_responses(f)
        return (self.Kp[case] * ha * g[:, 0] + self.Kd[case] * hr * g[:, 1]).reshape(shape)

    def evaluate_grid(self, f: np.ndarray) -> np.ndarray:
        """``L`` on per-case grids ``f [nc, nf]`` -> ``[nc, nf]`` (batched matrix products)."""
        f = np.atleast_2d(np.asarray(f, float))
        nc, nf = f.shape
        n = self.lam.shape[1]
        out = np.empty((nc, nf), complex)
        ha, hr = self.filter_responses(f)
        res = np.concatenate([self.r0, self.r1], axis=1).transpose(0, 2, 1)      # [nc, n, 4]
        step = max(1, 4_000_000 // max(1, nf * n))
        for c0 in range(0, nc, step):
            sl = slice(c0, c0 + step)
            w = 2 * np.pi * f[sl]
            x = np.exp(1j * w * self.T) if self.digital else 1j * w
            g = (1.0 / (x[..., None] - self.poles[sl, None, :])) @ res[sl]          # [k, nf, 4]
            if self.digital:
                g = (g[..., :2] + g[..., 2:] / x[..., None]) * np.exp(
                    -1j * w * self.T * self.whole_frames[sl, None])[..., None]
            else:
                g = g[..., :2] * np.exp(-x * self.delay_s[sl, None])[..., None]
            out[sl] = self.Kp[sl, None] * ha[sl] * g[..., 0] + self.Kd[sl, None] * hr[sl] * g[..., 1]
        for cc in self.dense:
            out[cc] = self.evaluate(np.full(nf, cc), f[cc])
        return out

    # ---------------------------------------------------------------- grids
    def fixed_roots(self) -> np.ndarray:
        """Poles and zeros of the filters (z-plane for a digital autopilot) and the
        transmission zeros of the nominal plant loop ``K_p C_att + K_d C_rat`` (s-plane,
        mapped to z), so that lightly damped zeros (tail-wags-dog) get points too."""
        ap = self.autopilot
        roots = [np.zeros(0, complex)]
        for filt in (ap.attitude_filter, ap.rate_filter):
            if filt is not None:
                roots += [filt.poles(), filt.zeros()]
        z = self.plant_zeros()
        if self.digital:  # far-LHP/RHP zeros map outside any useful grid; keep the finite ones
            with np.errstate(over="ignore", invalid="ignore"):
                z = np.exp(z * self.T)
            z = z[np.isfinite(z)]
        roots.append(z)
        return np.concatenate(roots)

    def plant_zeros(self, case: int = 0) -> np.ndarray:
        """Finite transmission zeros (s-plane) of ``K_p G_att + K_d G_rat`` without filters or delay."""
        if case in self.dense:
            return np.zeros(0, complex)
        lam, cm, b = self.lam[case], self.cm[case], self.g0[case] if not self.digital else None
        if b is None:   # modal input of the continuous plant: V^-1 B
            B = self.plant.B if self.plant.B.ndim == 2 else self.plant.B[case]
            b = np.linalg.solve(self.vecs[case], B[self.keep, 0].astype(complex))
        c = self.Kp[case] * cm[0] + self.Kd[case] * cm[1]
        n = lam.size
        M = np.zeros((n + 1, n + 1), complex)
        M[:n, :n], M[:n, n], M[n, :n] = np.diag(lam), b, c
        E = np.zeros((n + 1, n + 1))
        E[:n, :n] = np.eye(n)
        z = scipy.linalg.eigvals(M, E)
        return z[np.isfinite(z)]

    def band(self) -> tuple[float, float]:
        """Frequency band of the analysis: a decade below the slowest root up to the
        Nyquist frequency (digital) or 10x the fastest root (analog)."""
        lo, hi = default_band(self.lam, None)
        if self.digital:
            hi = 0.5 / self.T * (1 - 1e-9)
        else:
            fixed = self.fixed_roots()
            if fixed.size:
                hi = max(hi, 10 * np.abs(fixed).max() / (2 * np.pi))
        return lo, hi

    def grid(self, points_per_decade: int = 100, points_per_mode: int = 24) -> np.ndarray:
        """Mode-resolving grids ``[nc, nf]`` (see :mod:`workbench.grids`)."""
        lo, hi = self.band()
        fixed = self.fixed_roots()
        return batch_pole_grid(self.lam, None, lo, hi, points_per_decade=points_per_decade,
                               points_per_mode=points_per_mode,
                               fixed_roots=s_plane(fixed, self.T or None) if fixed.size else None)

    def frequency_response(self, frequency_hz=None, case: int = 0) -> FrequencyResponse:
        """The open loop of one case as a 1x1 :class:`FrequencyResponse` (input
        ``delta_c``, output ``L``; 1 + L convention)."""
        f = self.grid()[case] if frequency_hz is None else np.asarray(frequency_hz, float)
        f = np.unique(f)
        return FrequencyResponse(f, self.evaluate(case, f), ["L"], ["delta_c"],
                                 name=f"{self.ft.vehicle_name} {self.ft.name} open loop (Eq. 7)")

    # ---------------------------------------------------------------- modes
    def modes(self) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray, np.ndarray]:
        """Names, kinds and coupled frequency (Hz) / damping ``[nc, nm]`` of the slosh
        and bending modes, identified from the plant eigenvectors."""
        pm = self.plant
        idx = mode_coordinates(_reduced_plant(pm, self.keep), self.lam, self.vecs)
        lam = np.take_along_axis(self.lam, idx, axis=1)
        wn = np.abs(lam)
        return (tuple(m[0] for m in pm.modes), tuple(m[1] for m in pm.modes), wn / (2 * np.pi),
                -lam.real / np.maximum(wn, 1e-300))

    # --------------------------------------------------------- stability
    def open_loop_unstable_poles(self) -> tuple[np.ndarray, np.ndarray]:
        """Per case, the number ``P`` of unstable open-loop poles the loop sees (plant
        poles with Re > 0 that are controllable and observable, plus unstable filter
        poles) and the number of unstable plant poles it cannot see (hidden)."""
        res = np.abs(self.r0).max(axis=1) + np.abs(self.r1).max(axis=1)     # [nc, n]
        scale = res.max(axis=1, keepdims=True)
        seen = res > 1e-9 * scale
        unstable = self.lam.real > 1e-12 * np.maximum(np.abs(self.lam), 1.0)
        P = np.sum(unstable & seen, axis=1)
        hidden = np.sum(unstable & ~seen, axis=1)
        for filt in (self.autopilot.attitude_filter, self.autopilot.rate_filter):
            if filt is not None:
                p = filt.poles()
                P = P + int(np.sum(np.abs(p) > 1) if self.digital else np.sum(p.real > 0))
        for cc in self.dense:        # residues are not modal there: count every unstable pole
            P[cc] = np.sum(unstable[cc])
            hidden[cc] = 0
        return P, hidden

    def winding_ccw(self, f: np.ndarray, L: np.ndarray) -> np.ndarray:
        """Counter-clockwise winding of ``1 + L`` about 0 over the whole contour, from
        the unwrapped angle of ``1 + L`` on the grid plus the 0 Hz and Nyquist points
        (an independent check of the crossing count of :mod:`workbench.margins`).
        The grid must resolve the loop (the angle may not jump by 180 deg or more)."""
        cases = np.arange(self.nc)
        cols = [self.evaluate(cases, np.zeros(self.nc))[:, None], np.atleast_2d(L)]
        if self.digital:
            cols.append(self.evaluate(cases, np.full(self.nc, 0.5 / self.T))[:, None])
        ang = np.unwrap(np.angle(1.0 + np.concatenate(cols, axis=1)), axis=1)
        # the mirrored negative-frequency half doubles the change; 1 + L -> 1 at infinity (analog)
        return np.rint(2 * (ang[:, -1] - ang[:, 0]) / (2 * np.pi)).astype(int)


def _reduced_plant(pm: PlantMatrices, keep: np.ndarray) -> PlantMatrices:
    """The plant restricted to ``keep`` (generalized-coordinate bookkeeping adjusted)."""
    nq = int(np.sum(keep[:pm.nq]))
    pos = np.cumsum(keep) - 1
    modes = tuple((n, k, int(pos[i])) for n, k, i in pm.modes)
    w = pm.mass_weights[..., keep[:pm.nq]]
    return PlantMatrices(pm.A, pm.B, pm.C, pm.D, pm.states, pm.inputs, pm.outputs, modes, nq, w)


def _phi_integral(lam: np.ndarray, h) -> np.ndarray:
    """``(exp(lam h) - 1) / lam`` (``h`` at lam = 0), elementwise."""
    h = np.asarray(h, float)
    x = lam * h
    small = np.abs(x) < 1e-8
    return np.where(small, h * (1 + x / 2), np.expm1(np.where(small, 1.0, x)) / np.where(small, 1.0, lam))


def open_loop(ft: FlightTime, autopilot: PDAutopilot | None = None, params: dict | None = None, *,
              Kp=None, Kd=None, delay_s=None) -> LoopModel:
    """Build the Eq. 7 loop of a flight time (``params``: batched plant parameters of a
    dispersion; ``Kp``, ``Kd``, ``delay_s``: per-case arrays overriding the autopilot's)."""
    ap = autopilot or PDAutopilot.from_flight_time(ft)
    if ap.attitude_sensor not in [s.name for s in ft.attitude_sensors]:
        raise ValidationError(f"open_loop: {ap.attitude_sensor!r} is not an attitude sensor of this vehicle")
    gyros = [s.name for s in ft.rate_gyros]
    for g in ap.rate_weights:
        if g not in gyros:
            raise ValidationError(f"open_loop: {g!r} is not a rate gyro of this vehicle (have {gyros})")
    pm = plant_matrices(ft, params)
    A = np.asarray(pm.A)
    if A.ndim == 2:
        A = A[None]
    nc = max([A.shape[0]] + [np.size(x) for x in (Kp, Kd, delay_s) if x is not None])
    A = np.broadcast_to(A, (nc,) + A.shape[-2:])
    C = np.broadcast_to(pm.C, (nc,) + pm.C.shape[-2:])
    D = np.broadcast_to(pm.D, (nc,) + pm.D.shape[-2:])
    B = np.broadcast_to(pm.B, (nc,) + pm.B.shape[-2:])[..., 0]
    i_att = pm.output_index(f"theta_{ap.attitude_sensor}")
    c_att = C[:, i_att]
    c_rat = sum(w * C[:, pm.output_index(f"rate_{g}")] for g, w in ap.rate_weights.items())
    d_loop = np.abs(D[:, i_att, 0]).max() + sum(abs(w) * np.abs(D[:, pm.output_index(f"rate_{g}"), 0]).max()
                                                for g, w in ap.rate_weights.items())
    if d_loop > 0:
        raise ValidationError("open_loop: the sensors have direct feedthrough from delta_c; not supported")
    Cl = np.stack([c_att, c_rat], axis=1)                                  # [nc, 2, n]
    keep = _observed_states(A, Cl)
    A, B, Cl = A[:, keep][:, :, keep], B[:, keep], Cl[:, :, keep]
    lam, V = np.linalg.eig(A)
    cond = np.linalg.cond(V)
    good = np.isfinite(cond) & (cond < _COND_LIMIT)
    Vs = np.where(good[:, None, None], V, np.eye(V.shape[-1]))
    bm = np.linalg.solve(Vs, B[..., None].astype(complex))[..., 0]        # [nc, n]
    cm = Cl @ Vs                                                            # [nc, 2, n]

    T = ap.sample_time_s
    delay = np.broadcast_to(np.asarray(ap.delay_s if delay_s is None else delay_s, float), (nc,)).copy()
    if np.any(delay < 0):
        raise ValidationError("open_loop: delays must be >= 0")
    if T > 0:
        d = np.floor(delay / T + 1e-9)
        eps = np.clip(delay - d * T, 0.0, None)
        eps = np.where(eps < 1e-12 * T, 0.0, eps)
        h = T - eps
        g0 = _phi_integral(lam, h[:, None]) * bm
        g1 = np.exp(lam * h[:, None]) * _phi_integral(lam, eps[:, None]) * bm
        poles = np.exp(lam * T)
    else:
        d, eps = np.zeros(nc), np.zeros(nc)
        poles, g0, g1 = lam, bm, np.zeros_like(bm)
    r0, r1 = cm * g0[:, None, :], cm * g1[:, None, :]
    dense = {}
    for cc in np.flatnonzero(~good):
        dense[int(cc)] = _dense_case(A[cc], B[cc], Cl[cc], T, float(eps[cc]))
        r0[cc] = r1[cc] = 0.0
    kp = np.broadcast_to(np.asarray(ap.Kp if Kp is None else Kp, float), (nc,)).copy()
    kd = np.broadcast_to(np.asarray(ap.Kd_s if Kd is None else Kd, float), (nc,)).copy()
    return LoopModel(ft, ap, pm, keep, lam, V, cm, g0, g1, r0, r1, poles, d.astype(int), eps, delay, kp, kd, dense)


def _dense_case(A, B, C, T, eps):
    """Discretization by matrix exponentials for one case (ill-conditioned eigenvectors)."""
    if T <= 0:
        return A, B, C
    n = A.shape[0]

    def zoh(h):
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[:n, n] = A, B
        E = scipy.linalg.expm(M * h)
        return E[:n, :n], E[:n, n]
    Phi_h, G0 = zoh(T - eps)
    _, Ge = zoh(eps) if eps > 0 else (None, np.zeros(n))
    Phi, _ = zoh(T)
    return Phi, G0, Phi_h @ Ge, C


# -------------------------------------------------------- closed-loop poles
def closed_loop_poles(loop: LoopModel, pade_order: int = 6) -> np.ndarray:
    """Eigenvalues of the closed loop of every case ``[nc, N]`` (rows padded with 0).

    Digital autopilot: the exact sampled-data closed loop in ``z`` -- discrete plant
    (ZOH), past commands as delay states (modified z-transform for a fractional
    delay), filter states; stable iff all ``|z| < 1``.  Analog autopilot: the
    continuous closed loop in ``s`` with a Pade approximation (``pade_order``) of
    the delay; stable iff all ``Re s < 0``.  Cases with the same delay structure are
    assembled and solved as one batch.
    """
    ap = loop.autopilot
    fa = filter_state_space(ap.attitude_filter)
    fr = filter_state_space(ap.rate_filter)
    nc = loop.nc
    out: list = [None] * nc
    good = np.array([c not in loop.dense for c in range(nc)])
    if loop.digital:
        keys = loop.whole_frames * 2 + (loop.frac_delay_s > 0)
        for key in np.unique(keys[good]):
            idx = np.flatnonzero(good & (keys == key))
            Phi = _diag(loop.poles[idx])
            eig = np.linalg.eigvals(_cl_digital(Phi, loop.g0[idx], loop.g1[idx], loop.cm[idx], loop.Kp[idx],
                                                loop.Kd[idx], int(key // 2), bool(key % 2), fa, fr))
            for c, e in zip(idx, eig, strict=True):
                out[c] = e
        for c, (Phi, G0, G1, Cm) in loop.dense.items():
            out[c] = np.linalg.eigvals(_cl_digital(Phi[None], G0[None], G1[None], Cm[None], loop.Kp[[c]],
                                                   loop.Kd[[c]], int(loop.whole_frames[c]),
                                                   bool(loop.frac_delay_s[c] > 0), fa, fr))[0]
    else:
        for c in range(nc):
            if c in loop.dense:
                A, B, Cm = loop.dense[c]
                data = (A[None].astype(complex), B[None].astype(complex), Cm[None].astype(complex))
            else:
                data = (_diag(loop.lam[[c]]), loop.g0[[c]], loop.cm[[c]])
            out[c] = np.linalg.eigvals(_cl_analog(*data, loop.Kp[[c]], loop.Kd[[c]], float(loop.delay_s[c]),
                                                  pade_order, fa, fr))[0]
    width = max(v.size for v in out)
    return np.array([np.pad(v, (0, width - v.size)) for v in out])


def _diag(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape + (v.shape[-1],), complex)
    i = np.arange(v.shape[-1])
    out[..., i, i] = v
    return out


def _controller_rows(Cm, kp, kd, N, n, ia, ir, fa, fr):
    """Rows ``[k, N]`` giving ``u = -(K_p (C_a x_a + D_a y_att) + K_d (C_r x_r + D_r y_rat))``."""
    (_, _, Ca, Da), (_, _, Cr, Dr) = fa, fr
    u = np.zeros((Cm.shape[0], N), complex)
    u[:, :n] = -(kp[:, None] * Da[0, 0] * Cm[:, 0] + kd[:, None] * Dr[0, 0] * Cm[:, 1])
    u[:, ia] = -kp[:, None] * Ca[0]
    u[:, ir] = -kd[:, None] * Cr[0]
    return u


def _filter_blocks(M, Cm, n, ia, ir, fa, fr):
    """Filter states driven by the attitude and blended-rate measurements."""
    (Aa, Ba, _, _), (Ar, Br, _, _) = fa, fr
    M[:, ia, :n] = Ba[None, :, :1] * Cm[:, None, 0]
    M[:, ia, ia] = Aa
    M[:, ir, :n] = Br[None, :, :1] * Cm[:, None, 1]
    M[:, ir, ir] = Ar


def _cl_digital(Phi, G0, G1, Cm, kp, kd, d, frac, fa, fr):
    """Batched sampled-data closed-loop matrix: ``x+ = Phi x + G0 u[k-d] + G1 u[k-d-1]``."""
    k, n = G0.shape
    na, nr = fa[0].shape[0], fr[0].shape[0]
    m = d + (1 if frac else 0)                   # past commands kept as states
    N = n + m + na + nr
    ia, ir = slice(n + m, n + m + na), slice(n + m + na, N)
    M = np.zeros((k, N, N), complex)
    urow = _controller_rows(Cm, kp, kd, N, n, ia, ir, fa, fr)

    def past(j):                                  # rows giving u[k-j]
        if j == 0:
            return urow
        r = np.zeros((k, N), complex)
        r[:, n + j - 1] = 1.0
        return r
    M[:, :n, :n] = Phi
    M[:, :n] += G0[:, :, None] * past(d)[:, None, :]
    if frac:
        M[:, :n] += G1[:, :, None] * past(d + 1)[:, None, :]
    if m:
        M[:, n] = urow
        for j in range(1, m):
            M[:, n + j, n + j - 1] = 1.0
    _filter_blocks(M, Cm, n, ia, ir, fa, fr)
    return M


def _cl_analog(A, B, Cm, kp, kd, tau, pade_order, fa, fr):
    """Batched continuous closed-loop matrix, the delay by a Pade approximation."""
    k, n = B.shape
    if tau > 0:
        import control
        Ad, Bd, Cd, Dd = scipy.signal.tf2ss(*control.pade(tau, pade_order))
    else:
        Ad, Bd, Cd, Dd = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    nd, na, nr = Ad.shape[0], fa[0].shape[0], fr[0].shape[0]
    N = n + nd + na + nr
    idl, ia, ir = slice(n, n + nd), slice(n + nd, n + nd + na), slice(n + nd + na, N)
    M = np.zeros((k, N, N), complex)
    urow = _controller_rows(Cm, kp, kd, N, n, ia, ir, fa, fr)
    ud = Dd[0, 0] * urow                          # delayed command u_d = C_d x_d + D_d u
    ud[:, idl] += Cd[0]
    M[:, :n, :n] = A
    M[:, :n] += B[:, :, None] * ud[:, None, :]
    if nd:
        M[:, idl] = Bd[None, :, :1] * urow[:, None, :]
        M[:, idl, idl] += Ad
    _filter_blocks(M, Cm, n, ia, ir, fa, fr)
    return M


# -------------------------------------------------------------------- Eq. 9
def required_rate_filter(loop: LoopModel, frequency_hz: float, r: float | None = None,
                         phi_b_deg: float = -270.0, case: int = 0) -> tuple[complex, float]:
    """Seed 000 Eq. 9: the rate-filter response that puts the open loop at
    ``r e^(j phi_b)`` at the bending frequency, with the attitude filter fixed.

    ``H_rat = (K_d G_rat)^-1 (r e^(j phi_b) - K_p H_att G_att)``; ``r`` defaults to
    ``|G'_OL|``, the open-loop magnitude with ``H_rat = 1`` (Eq. 8), and
    ``phi_b`` to the critical phase ``-3 pi / 2``.  Returns ``H_rat`` and its
    phase in degrees in ``(-360, 0]`` (the filter phase *lag* requirement).
    """
    f = np.array([float(frequency_hz)])
    g = loop.plant_response(np.array([case]), f)[0]
    ha, _ = loop.filter_responses(f)
    kp, kd = loop.Kp[case], loop.Kd[case]
    if r is None:
        r = abs(kp * ha[0] * g[0] + kd * g[1])
    h = (r * np.exp(1j * np.radians(phi_b_deg)) - kp * ha[0] * g[0]) / (kd * g[1])
    ph = math.degrees(np.angle(h))
    return complex(h), ph - 360.0 if ph > 0 else ph


# ---------------------------------------------------------------- blending
@dataclass
class BlendResult:
    """Rate-gyro blend weights and the blended modal slopes (rad/m)."""

    weights: dict
    blended_slope: dict
    gyro_slopes: dict
    status: str
    objective: float


def blend_rate_gyros(ft: FlightTime, modes=None, *, zero: bool = False, keep_sign: dict | None = None,
                     min_slope_rad_per_m: float = 0.0, bounds: tuple[float, float] = (-1.0, 2.0),
                     regularization: float = 1e-4, gyros=None) -> BlendResult:
    """Optimal blending of several rate gyros (seed 000 abstract; lv_model.md 1.7).

    Weights ``w`` with ``sum w = 1`` keep the rigid-body rate exactly; the blended
    slope of mode ``i`` is ``sum_k w_k phi_i'(x_k)``.  Minimizes the squared blended
    slopes of the chosen ``modes`` (names or indices; default all), each scaled by
    its largest gyro slope, plus ``regularization |w|^2`` (noise); ``zero=True`` makes
    them equality constraints.  ``keep_sign`` (mode -> +1/-1) forces a sign (and
    magnitude ``min_slope_rad_per_m``) on modes to be phase-stabilized.  A small
    convex QP solved by cvxpy with CLARABEL; infeasible -> :class:`DesignError`.
    """
    import cvxpy as cp

    names = [m.name for m in ft.bending]
    gy = [s.name for s in ft.rate_gyros] if gyros is None else list(gyros)
    if not gy:
        raise ValidationError("blend_rate_gyros: the vehicle has no rate gyros")

    def index(m):
        if isinstance(m, (int, np.integer)):
            return int(m)
        if m not in names:
            raise ValidationError(f"blend_rate_gyros: no bending mode {m!r} (have {names})")
        return names.index(m)
    sel = list(range(len(names))) if modes is None else [index(m) for m in modes]
    S = np.array([[ft.bending[i].slope_at_sensor_rad_per_m[g] for g in gy] for i in range(len(names))])
    scale = np.maximum(np.abs(S).max(axis=1, keepdims=True), 1e-12)
    w = cp.Variable(len(gy))
    cons = [cp.sum(w) == 1, w >= bounds[0], w <= bounds[1]]
    Ssel = (S / scale)[sel]
    if zero:
        cons.append(S[sel] @ w == 0)
        obj = cp.Minimize(cp.sum_squares(w))
    else:
        obj = cp.Minimize(cp.sum_squares(Ssel @ w) + regularization * cp.sum_squares(w))
    for m, sgn in (keep_sign or {}).items():
        i = index(m)
        cons.append(float(np.sign(sgn)) * (S[i] @ w) >= min_slope_rad_per_m)
    prob = cp.Problem(obj, cons)
    prob.solve(solver=cp.CLARABEL)
    if prob.status not in ("optimal", "optimal_inaccurate") or w.value is None:
        raise DesignError(f"blend_rate_gyros: no blend satisfies the constraints (solver status {prob.status})")
    wv = np.asarray(w.value, float)
    return BlendResult({g: float(x) for g, x in zip(gy, wv, strict=True)},
                       {names[i]: float(S[i] @ wv) for i in range(len(names))},
                       {names[i]: {g: float(S[i, k]) for k, g in enumerate(gy)} for i in range(len(names))},
                       prob.status, float(prob.value))
