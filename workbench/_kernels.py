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
def _closed_loop_pivoted(G, K, s, f, of, omap):
    """One frequency ``f`` by Gauss-Jordan with partial pivoting into row ``f`` of ``of``
    (entry ``omap[p]`` at position ``p``); False if singular."""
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
    x = np.empty((m, n), np.complex128)
    for r in range(m):
        for c in range(n):
            acc = 0j
            for j in range(n):
                acc += G[f, r, j] * a[j, c]
            x[r, perm[c]] = acc
    row = of[f]
    for p in range(m * n):
        e = omap[p]
        v = x[e // n, e % n]
        row[2 * p] = v.real
        row[2 * p + 1] = v.imag
    return True


@numba.njit(cache=True, fastmath=_FAST, boundscheck=False)
def _closed_loop_kernel(G, K, gf, kf, of, gmap, kmap, omap, s, u):
    """``out = G (I - s K G)^-1``; returns the number of singular frequencies.

    ``gf``, ``kf``, ``of`` are the inputs and the output as C-contiguous float rows
    ``[nf, 2 * entries]`` (real, imaginary interleaved); ``gmap[p]`` is the entry
    ``j * n + c`` of ``G`` stored at position ``p`` of a row (``kmap``: ``r * m + j`` of
    ``K``; ``omap``: of the output), so transposed storage needs no copy.  ``G`` and ``K``
    (complex, any strides) serve the pivoted re-solve.  Every inner loop runs over the
    frequencies of a block (contiguous, so the compiler vectorizes it); the loops over
    matrix indices are outside.
    """
    nf, m, n = G.shape
    B = _BLOCK
    wg = gf.shape[1]
    wk = kf.shape[1]
    gb = np.empty((2 * m * n, B))  # rows 2 (j n + c) and 2 (j n + c) + 1: Re, Im of G[j, c]
    kb = np.empty((2 * n * m, B))  # rows 2 (r m + j), + 1: K[r, j]
    ab = np.empty((2 * n * n, B))  # rows 2 (r n + c), + 1: A[r, c]
    ok = np.empty(B, np.bool_)
    ir = np.empty(B)
    ii = np.empty(B)
    mx = np.empty(B)
    u2 = u * u
    singular = 0
    for f0 in range(0, nf, B):
        nb = min(B, nf - f0)
        for b in range(nb):
            row = gf[f0 + b]
            for p in range(wg // 2):
                e = 2 * gmap[p]
                gb[e, b] = row[2 * p]
                gb[e + 1, b] = row[2 * p + 1]
            row = kf[f0 + b]
            for p in range(wk // 2):
                e = 2 * kmap[p]
                kb[e, b] = row[2 * p]
                kb[e + 1, b] = row[2 * p + 1]
        # A = I - s K G
        for r in range(n):
            for c in range(n):
                a_r = ab[2 * (r * n + c)]
                a_i = ab[2 * (r * n + c) + 1]
                d = 1.0 if r == c else 0.0
                for b in range(nb):
                    a_r[b] = d
                    a_i[b] = 0.0
                for j in range(m):
                    k_r = kb[2 * (r * m + j)]
                    k_i = kb[2 * (r * m + j) + 1]
                    g_r = gb[2 * (j * n + c)]
                    g_i = gb[2 * (j * n + c) + 1]
                    for b in range(nb):
                        a_r[b] -= s * (k_r[b] * g_r[b] - k_i[b] * g_i[b])
                        a_i[b] -= s * (k_r[b] * g_i[b] + k_i[b] * g_r[b])
        for b in range(nb):
            ok[b] = True
        # A = L U in place, no row exchanges; threshold test on every pivot
        for k in range(n):
            p_r = ab[2 * (k * n + k)]
            p_i = ab[2 * (k * n + k) + 1]
            for b in range(nb):
                mx[b] = 0.0
            for r in range(k + 1, n):
                l_r = ab[2 * (r * n + k)]
                l_i = ab[2 * (r * n + k) + 1]
                for b in range(nb):
                    mx[b] = max(mx[b], l_r[b] * l_r[b] + l_i[b] * l_i[b])
            for b in range(nb):
                p2 = p_r[b] * p_r[b] + p_i[b] * p_i[b]
                good = p2 >= u2 * mx[b] and p2 > 0.0
                ok[b] = ok[b] and good
                p2 = p2 if good else 1.0
                ir[b] = p_r[b] / p2
                ii[b] = -p_i[b] / p2
            for r in range(k + 1, n):
                l_r = ab[2 * (r * n + k)]
                l_i = ab[2 * (r * n + k) + 1]
                for b in range(nb):
                    lr = l_r[b] * ir[b] - l_i[b] * ii[b]
                    li = l_r[b] * ii[b] + l_i[b] * ir[b]
                    l_r[b] = lr
                    l_i[b] = li
                for c in range(k + 1, n):
                    u_r = ab[2 * (k * n + c)]
                    u_i = ab[2 * (k * n + c) + 1]
                    x_r = ab[2 * (r * n + c)]
                    x_i = ab[2 * (r * n + c) + 1]
                    for b in range(nb):
                        x_r[b] -= l_r[b] * u_r[b] - l_i[b] * u_i[b]
                        x_i[b] -= l_r[b] * u_i[b] + l_i[b] * u_r[b]
        # X L U = G: first Y U = G column by column (Y overwrites G) ...
        for c in range(n):
            p_r = ab[2 * (c * n + c)]
            p_i = ab[2 * (c * n + c) + 1]
            for b in range(nb):
                p2 = p_r[b] * p_r[b] + p_i[b] * p_i[b]
                p2 = p2 if p2 > 0.0 else 1.0
                ir[b] = p_r[b] / p2
                ii[b] = -p_i[b] / p2
            for r in range(m):
                y_r = gb[2 * (r * n + c)]
                y_i = gb[2 * (r * n + c) + 1]
                for k in range(c):
                    x_r = gb[2 * (r * n + k)]
                    x_i = gb[2 * (r * n + k) + 1]
                    u_r = ab[2 * (k * n + c)]
                    u_i = ab[2 * (k * n + c) + 1]
                    for b in range(nb):
                        y_r[b] -= x_r[b] * u_r[b] - x_i[b] * u_i[b]
                        y_i[b] -= x_r[b] * u_i[b] + x_i[b] * u_r[b]
                for b in range(nb):
                    yr = y_r[b]
                    yi = y_i[b]
                    y_r[b] = yr * ir[b] - yi * ii[b]
                    y_i[b] = yr * ii[b] + yi * ir[b]
        # ... then X L = Y backwards (L unit lower)
        for c in range(n - 2, -1, -1):
            for r in range(m):
                y_r = gb[2 * (r * n + c)]
                y_i = gb[2 * (r * n + c) + 1]
                for k in range(c + 1, n):
                    x_r = gb[2 * (r * n + k)]
                    x_i = gb[2 * (r * n + k) + 1]
                    l_r = ab[2 * (k * n + c)]
                    l_i = ab[2 * (k * n + c) + 1]
                    for b in range(nb):
                        y_r[b] -= x_r[b] * l_r[b] - x_i[b] * l_i[b]
                        y_i[b] -= x_r[b] * l_i[b] + x_i[b] * l_r[b]
        for b in range(nb):
            row = of[f0 + b]
            for p in range(wg // 2):
                e = 2 * omap[p]
                row[2 * p] = gb[e, b]
                row[2 * p + 1] = gb[e + 1, b]
        # frequencies whose pivots failed the threshold: again, with partial pivoting
        for b in range(nb):
            if not ok[b]:
                if not _closed_loop_pivoted(G, K, s, f0 + b, of, omap):
                    singular += 1
    return singular


def _rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """``x [nf, a, b]`` complex as C-contiguous float rows ``[nf, 2 a b]`` without a copy
    where ``x`` or its matrix transpose is C-contiguous, and the entry map: position
    ``p`` of a row holds entry ``i * b + j`` of ``x[f]``.  Also says whether transposed."""
    nf, a, b = x.shape
    idx = np.arange(a * b, dtype=np.int64)
    if x.flags.c_contiguous:
        return x.view(np.float64).reshape(nf, 2 * a * b), idx, False
    xt = x.transpose(0, 2, 1)
    if xt.flags.c_contiguous:  # row position p = j * a + i holds x[f, i, j]
        return xt.view(np.float64).reshape(nf, 2 * a * b), (idx % a) * b + idx // a, True
    x = np.ascontiguousarray(x)
    return x.view(np.float64).reshape(nf, 2 * a * b), idx, False


def closed_loop(g: np.ndarray, k: np.ndarray, sign: float = -1.0) -> tuple[np.ndarray, int]:
    """``G (I - sign K G)^-1`` for every frequency.

    ``g`` is ``[nf, m, n]`` complex, ``k`` is ``[nf, n, m]`` (any strides; the
    loop matrix ``I - sign K G`` is ``n x n``).  Returns ``(out [nf, m, n],
    n_singular)``; frequencies where the loop matrix is singular hold garbage and
    are counted in ``n_singular`` (the caller raises).  Where ``g`` is the matrix
    transpose of a C-contiguous array, so is ``out`` (``out.transpose(0, 2, 1)`` is
    then C-contiguous), and neither is copied.
    """
    g = np.asarray(g, np.complex128)
    k = np.asarray(k, np.complex128)
    nf, m, n = g.shape
    if nf == 0:
        return np.empty(g.shape, np.complex128), 0
    gf, gmap, transposed = _rows(g)
    kf, kmap, _ = _rows(k)
    if transposed:
        out = np.empty((nf, n, m), np.complex128).transpose(0, 2, 1)
    else:
        out = np.empty((nf, m, n), np.complex128)
    of, omap, _ = _rows(out)
    bad = _closed_loop_kernel(g, k, gf, kf, of, gmap, kmap, omap, float(sign), _THRESHOLD)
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
