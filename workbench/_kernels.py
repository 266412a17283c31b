"""Compiled inner loops (numba) behind the frequency-response and filter value types.

Two operations are applied to every frequency of a grid and are too small per
frequency for numpy's batched LAPACK / BLAS calls to run near the machine's speed:

* :func:`closed_loop` -- ``G (I - s K G)^-1`` for ``G [nf, m, n]``, ``K [nf, n, m]``
  (the push-through form of a MIMO feedback loop, ``FrequencyResponse.feedback``);
* :func:`cascade_response` -- the product over sections of ``b_k(x) / a_k(x)``
  (``Filter.response``).

The closed loop is computed for blocks of 128 frequencies at a time with the
frequency as the innermost (vectorized) index and real and imaginary parts in
separate arrays.  ``I - s K G`` is LU-factorized without row exchanges, which is
accepted at a frequency only if every pivot is at least ``threshold`` (0.1) times
the largest entry below it in its column -- threshold pivoting, whose growth factor
is bounded by ``(1 + 1/threshold)^(n-1)``.  Frequencies that fail the test are
solved again one by one with partial pivoting.  A zero pivot there means the loop
matrix is singular and is reported to the caller.

The results equal numpy's batched ``inv`` and matrix products to rounding
(tests compare them on random and on pivot-requiring matrices).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["closed_loop", "cascade_response"]

_BLOCK = 128
_THRESHOLD = 0.1
_FAST = {"contract", "arcp", "nsz"}  # no reassociation: results do not depend on the block layout


@numba.njit(cache=True, fastmath=_FAST, boundscheck=False)
def _closed_loop_pivoted(G, K, s, f, out):
    """One frequency ``f`` by Gauss-Jordan with partial pivoting; False if singular."""
    m, n = G.shape[1], G.shape[2]
    a = np.empty((n, n), np.complex128)
    perm = np.arange(n)
    for r in range(n):
        for c in range(n):
            acc = 0j
            for j in range(m):
                acc += K[f, r, j] * G[f, j, c]
            a[r, c] = -s * acc
        a[r, r] += 1.0
    for col in range(n):
        p = col
        best = abs(a[col, col])
        for r in range(col + 1, n):
            v = abs(a[r, col])
            if v > best:
                best = v
                p = r
        if best == 0.0:
            return False
        if p != col:
            for c in range(n):
                t = a[col, c]
                a[col, c] = a[p, c]
                a[p, c] = t
            t2 = perm[col]
            perm[col] = perm[p]
            perm[p] = t2
        d = 1.0 / a[col, col]
        a[col, col] = 1.0
        for c in range(n):
            a[col, c] *= d
        for r in range(n):
            if r != col:
                q = a[r, col]
                a[r, col] = 0.0
                for c in range(n):
                    a[r, c] -= q * a[col, c]
    # a = (P A)^-1, so A^-1[:, perm[c]] = a[:, c]
    for r in range(m):
        for c in range(n):
            acc = 0j
            for j in range(n):
                acc += G[f, r, j] * a[j, c]
            out[f, r, perm[c]] = acc
    return True


@numba.njit(cache=True, fastmath=_FAST, boundscheck=False)
def _closed_loop_kernel(G, K, s, u, out):
    """``out = G (I - s K G)^-1``; returns the number of singular frequencies.

    Every inner loop runs over the frequencies of a block (contiguous, so the
    compiler vectorizes it); the loops over matrix indices are outside.
    """
    nf, m, n = G.shape
    B = _BLOCK
    gr = np.empty((m, n, B))
    gi = np.empty((m, n, B))
    kr = np.empty((n, m, B))
    ki = np.empty((n, m, B))
    ar = np.empty((n, n, B))
    ai = np.empty((n, n, B))
    ok = np.empty(B, np.bool_)
    ir = np.empty(B)
    ii = np.empty(B)
    mx = np.empty(B)
    u2 = u * u
    singular = 0
    for f0 in range(0, nf, B):
        nb = min(B, nf - f0)
        for b in range(nb):
            for j in range(m):
                for c in range(n):
                    v = G[f0 + b, j, c]
                    gr[j, c, b] = v.real
                    gi[j, c, b] = v.imag
            for r in range(n):
                for j in range(m):
                    v = K[f0 + b, r, j]
                    kr[r, j, b] = v.real
                    ki[r, j, b] = v.imag
        # A = I - s K G
        for r in range(n):
            for c in range(n):
                d = 1.0 if r == c else 0.0
                for b in range(nb):
                    ar[r, c, b] = d
                    ai[r, c, b] = 0.0
                for j in range(m):
                    for b in range(nb):
                        ar[r, c, b] -= s * (kr[r, j, b] * gr[j, c, b] - ki[r, j, b] * gi[j, c, b])
                        ai[r, c, b] -= s * (kr[r, j, b] * gi[j, c, b] + ki[r, j, b] * gr[j, c, b])
        for b in range(nb):
            ok[b] = True
        # A = L U in place, no row exchanges; threshold test on every pivot
        for k in range(n):
            for b in range(nb):
                mx[b] = 0.0
            for r in range(k + 1, n):
                for b in range(nb):
                    mx[b] = max(mx[b], ar[r, k, b] * ar[r, k, b] + ai[r, k, b] * ai[r, k, b])
            for b in range(nb):
                p2 = ar[k, k, b] * ar[k, k, b] + ai[k, k, b] * ai[k, k, b]
                good = p2 >= u2 * mx[b] and p2 > 0.0
                ok[b] = ok[b] and good
                p2 = p2 if good else 1.0
                ir[b] = ar[k, k, b] / p2
                ii[b] = -ai[k, k, b] / p2
            for r in range(k + 1, n):
                for b in range(nb):
                    lr = ar[r, k, b] * ir[b] - ai[r, k, b] * ii[b]
                    li = ar[r, k, b] * ii[b] + ai[r, k, b] * ir[b]
                    ar[r, k, b] = lr
                    ai[r, k, b] = li
                for c in range(k + 1, n):
                    for b in range(nb):
                        lr = ar[r, k, b]
                        li = ai[r, k, b]
                        ar[r, c, b] -= lr * ar[k, c, b] - li * ai[k, c, b]
                        ai[r, c, b] -= lr * ai[k, c, b] + li * ar[k, c, b]
        # X L U = G: first Y U = G column by column (Y overwrites G) ...
        for c in range(n):
            for b in range(nb):
                p2 = ar[c, c, b] * ar[c, c, b] + ai[c, c, b] * ai[c, c, b]
                p2 = p2 if p2 > 0.0 else 1.0
                ir[b] = ar[c, c, b] / p2
                ii[b] = -ai[c, c, b] / p2
            for r in range(m):
                for k in range(c):
                    for b in range(nb):
                        gr[r, c, b] -= gr[r, k, b] * ar[k, c, b] - gi[r, k, b] * ai[k, c, b]
                        gi[r, c, b] -= gr[r, k, b] * ai[k, c, b] + gi[r, k, b] * ar[k, c, b]
                for b in range(nb):
                    yr = gr[r, c, b]
                    yi = gi[r, c, b]
                    gr[r, c, b] = yr * ir[b] - yi * ii[b]
                    gi[r, c, b] = yr * ii[b] + yi * ir[b]
        # ... then X L = Y backwards (L unit lower)
        for c in range(n - 2, -1, -1):
            for r in range(m):
                for k in range(c + 1, n):
                    for b in range(nb):
                        gr[r, c, b] -= gr[r, k, b] * ar[k, c, b] - gi[r, k, b] * ai[k, c, b]
                        gi[r, c, b] -= gr[r, k, b] * ai[k, c, b] + gi[r, k, b] * ar[k, c, b]
        for b in range(nb):
            for r in range(m):
                for c in range(n):
                    out[f0 + b, r, c] = complex(gr[r, c, b], gi[r, c, b])
        # frequencies whose pivots failed the threshold: again, with partial pivoting
        for b in range(nb):
            if not ok[b]:
                if not _closed_loop_pivoted(G, K, s, f0 + b, out):
                    singular += 1
    return singular


def closed_loop(g: np.ndarray, k: np.ndarray, sign: float = -1.0) -> tuple[np.ndarray, int]:
    """``G (I - sign K G)^-1`` for every frequency.

    ``g`` is ``[nf, m, n]`` complex, ``k`` is ``[nf, n, m]`` (any strides; the
    loop matrix ``I - sign K G`` is ``n x n``).  Returns ``(out [nf, m, n],
    n_singular)``; frequencies where the loop matrix is singular hold garbage and
    are counted in ``n_singular`` (the caller raises).
    """
    g = np.asarray(g, np.complex128)
    k = np.asarray(k, np.complex128)
    out = np.empty(g.shape, np.complex128)
    if g.shape[0] == 0:
        return out, 0
    bad = _closed_loop_kernel(g, k, float(sign), _THRESHOLD, out)
    return out, int(bad)


@numba.njit(cache=True, fastmath=_FAST, boundscheck=False)
def _cascade_kernel(b, a, x, acc):
    nsec, length = b.shape
    for f in range(x.size):
        xv = x[f]
        h = acc[f]
        for k in range(nsec):
            num = complex(b[k, 0], 0.0)
            den = complex(a[k, 0], 0.0)
            for i in range(1, length):
                num = num * xv + b[k, i]
                den = den * xv + a[k, i]
            h *= num / den
        acc[f] = h


def cascade_response(b: np.ndarray, a: np.ndarray, x: np.ndarray, acc: np.ndarray) -> None:
    """``acc *= prod_k b_k(x) / a_k(x)`` in place, Horner in ``x`` per frequency.

    ``b``, ``a`` are ``[nsec, L]`` float coefficients, highest power of ``x``
    first; ``x`` and ``acc`` are ``[nf]`` complex.  Each section is divided
    separately (as ``num_k / den_k``), so long cascades neither overflow nor lose
    the cancellation of a zero on a pole.
    """
    _cascade_kernel(np.ascontiguousarray(b, np.float64), np.ascontiguousarray(a, np.float64),
                    np.ascontiguousarray(x, np.complex128), acc)
