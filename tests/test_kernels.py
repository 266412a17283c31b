"""The compiled kernels against plain numpy on the same data."""

import numpy as np
import pytest

from workbench import FrequencyResponse
from workbench._kernels import cascade_response, closed_loop
from workbench.errors import ValidationError


def _random(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def _reference(g, k, sign):
    n = g.shape[2]
    return g @ np.linalg.inv(np.eye(n) - sign * (k @ g))


@pytest.mark.parametrize("m,n", [(5, 3), (3, 3), (1, 1), (7, 2), (2, 6)])
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_closed_loop_equals_numpy(m, n, sign):
    rng = np.random.default_rng(m * 10 + n)
    g, k = _random(rng, 300, m, n), _random(rng, 300, n, m)   # 300: not a multiple of the block
    out, singular = closed_loop(g, k, sign)
    assert singular == 0
    ref = _reference(g, k, sign)
    assert np.max(np.abs(out - ref) / np.abs(ref).max(axis=(1, 2))[:, None, None]) < 1e-11


def test_closed_loop_needs_pivoting():
    """Loop matrices with zero and tiny leading pivots take the pivoted path and stay exact."""
    rng = np.random.default_rng(1)
    nf, n = 64, 3
    a = _random(rng, nf, n, n)
    a[::2, 0, 0] = 0.0              # zero pivot: no LU without row exchanges exists
    a[1::2, 0, 0] = 1e-9            # tiny pivot: threshold pivoting rejects it
    g = np.broadcast_to(np.eye(n), (nf, n, n)).astype(complex)
    k = np.eye(n) - a               # I - (+1) K G = a  with G = I
    out, singular = closed_loop(g, k, 1.0)
    assert singular == 0
    np.testing.assert_allclose(out, np.linalg.inv(a), rtol=0, atol=1e-9 * np.abs(np.linalg.inv(a)).max())


def _layout(x, how):
    """``x`` itself, as the matrix transpose of a C-contiguous array, or strided."""
    if how == "transposed":
        return np.ascontiguousarray(x.transpose(0, 2, 1)).transpose(0, 2, 1)
    if how == "strided":
        big = np.zeros((2 * x.shape[0],) + x.shape[1:], complex)
        big[::2] = x
        return big[::2]
    return x


@pytest.mark.parametrize("how", ["contiguous", "transposed", "strided"])
def test_closed_loop_any_layout_and_pivoting(how):
    """Storage order changes neither the result nor the pivoted re-solve's output placement."""
    rng = np.random.default_rng(11)
    nf, m, n = 260, 4, 3
    g, k = _random(rng, nf, m, n), _random(rng, nf, n, m)
    k[::3] = 0.0
    k[::3, :, :n] = (np.eye(n) - np.array([[1e-9, 1, 0.5], [1, 2, 0.3], [0.2, 0.1, 1]]))
    g[::3, :n, :] = np.eye(n)       # I - K G has a 1e-9 leading pivot at every third frequency
    ref = _reference(g, k, 1.0)
    out, singular = closed_loop(_layout(g, how), _layout(k, how), 1.0)
    assert singular == 0
    assert np.max(np.abs(out - ref) / np.abs(ref).max(axis=(1, 2))[:, None, None]) < 1e-9
    if how == "transposed":            # output follows the input's storage, no copy needed
        assert out.transpose(0, 2, 1).flags.c_contiguous


def test_closed_loop_counts_singular_frequencies():
    g = np.broadcast_to(np.eye(2), (10, 2, 2)).astype(complex)
    k = np.zeros((10, 2, 2), complex)
    k[3] = [[1.0, 0.0], [0.5, 1.0]]   # I - K G is singular (rank 1) at frequency 3 only
    out, singular = closed_loop(g, k, 1.0)
    assert singular == 1
    np.testing.assert_allclose(out[:3], g[:3])


def test_feedback_raises_on_singular_loop():
    f = np.array([1.0, 2.0])
    g = FrequencyResponse(f, np.broadcast_to(np.eye(2), (2, 2, 2)).astype(complex))
    k = FrequencyResponse(f, -np.broadcast_to(np.eye(2), (2, 2, 2)).astype(complex))   # I + K G = 0
    with pytest.raises(ValidationError, match="singular"):
        g.feedback(k)


def test_feedback_both_orientations_against_numpy():
    rng = np.random.default_rng(7)
    f = np.geomspace(0.1, 10, 200)
    for ny, nu in ((5, 3), (3, 5)):
        g = FrequencyResponse(f, _random(rng, 200, ny, nu))
        k = FrequencyResponse(f, _random(rng, 200, nu, ny))
        ref = np.linalg.solve(np.eye(ny) + g.data @ k.data, g.data)
        np.testing.assert_allclose(g.feedback(k).data, ref, rtol=1e-10, atol=1e-12)


def test_cascade_response_equals_numpy_horner():
    rng = np.random.default_rng(3)
    b, a = rng.standard_normal((6, 3)), rng.standard_normal((6, 3))
    x = np.exp(1j * np.linspace(0.01, 3.1, 500))
    acc = np.full(x.size, 2.0 + 0j)
    cascade_response(b, a, x, acc)
    ref = 2.0 * np.prod([np.polyval(b[i], x) / np.polyval(a[i], x) for i in range(6)], axis=0)
    np.testing.assert_allclose(acc, ref, rtol=1e-12)
