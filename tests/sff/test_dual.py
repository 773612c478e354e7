"""Forward-mode tangents (`sff.dual.Dual`) against central differences, on the operations the
claim construction uses, and the conventions at kinks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.sff import profile
from sffaudit.sff.dual import Dual, primal, seed


def _composite(x):
    """A function of (M, 2) inputs touching every supported operation (values away from
    kinks for the hypothesis draws below)."""
    a, b = x[:, 0], x[:, 1]
    c = np.cos(a) * np.sin(b) + np.exp(-a / 3.0) - np.sqrt(b * b + 1.0) / (2.0 + a * a)
    c = c + np.tan(0.3 * a) * np.arctan(b) - np.abs(b - 10.0) + (a + 7.0) % 3.0
    c = np.where(a > b, c * a, c - b) + np.minimum(a, 2 * b) - np.maximum(b, -a) ** 2
    return np.clip(c, -1e6, 1e6) + np.stack([a, b], 1)[:, 1]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_tangents_match_central_differences(seed_):
    rng = np.random.default_rng(seed_)
    x = rng.uniform(-2, 2, (16, 2))
    x = x[np.abs(x[:, 0] - x[:, 1]) > 1e-3]  # away from the where / min / max switches
    x = x[np.abs(x[:, 0] - 2 * x[:, 1]) > 1e-3]
    x = x[np.abs(x[:, 1] + x[:, 0]) > 1e-3]
    x = x[np.abs(np.remainder(x[:, 0] + 7.0, 3.0) - 1.5) < 1.49]
    out = _composite(seed(x))
    np.testing.assert_allclose(primal(out), _composite(x), rtol=0, atol=1e-12)
    h = 1e-6
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        fd = (_composite(x + e) - _composite(x - e)) / (2 * h)
        np.testing.assert_allclose(out.tangent[j], fd, rtol=1e-6, atol=1e-6)


def test_profile_distance_derivative_in_speed_is_closed_form():
    """d s / d v0 of the braking profile: tau1 + a0-free terms, checked in each phase."""
    v = Dual(np.array([8.0, 8.0, 0.0]), np.ones((1, 3)))
    tau = np.array([0.2, 3.0, 1.0])  # in the reaction, braking, standing still
    s = profile.distance(v, 0.0, 0.5, 4.0, tau)
    # reaction (a0 = 0): s = v tau -> ds/dv = tau; braking: s = v r + v tau2 - b tau2^2 / 2
    # with tau2 = v / b at the stop (3.0 s > 0.5 + 2.0) -> ds/dv = r + v / b
    np.testing.assert_allclose(s.tangent[0], [0.2, 0.5 + 8.0 / 4.0, 0.5 + 0.0])


def test_kink_conventions():
    """clip passes the tangent on its bounds (a car at exactly v = 0), min / max share it on
    a tie, sqrt has tangent 0 at 0, piecewise-constant results are plain arrays."""
    v = seed(np.array([[0.0], [-1.0], [2.0]]))[:, 0]
    assert np.array_equal(np.clip(v, 0.0, None).tangent[0], [1.0, 0.0, 1.0])
    a, b = Dual(np.array([1.0]), [[1.0]]), Dual(np.array([1.0]), [[3.0]])
    assert float(np.maximum(a, b).tangent[0, 0]) == 2.0
    assert float(np.minimum(a, b).tangent[0, 0]) == 2.0
    assert float(np.sqrt(Dual(np.array([0.0]), [[1.0]])).tangent[0, 0]) == 0.0
    assert type(np.floor(a)) is np.ndarray and type(a < b) is np.ndarray
