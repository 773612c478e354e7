"""The smooth overlap kernel (`kernels.smooth_overlap`): its soft step, its area against closed
forms and its hand-written derivative against central finite differences of its own area."""

from __future__ import annotations

import numpy as np
import pytest

from sffaudit.sff.kernels.smooth_overlap import _soft, overlap_grad

EPS = 0.25
G8, W8 = np.polynomial.legendre.leggauss(8)


def _area(pa, pb, ha, hb, eps=EPS, nodes=8):
    g, w = np.polynomial.legendre.leggauss(nodes)
    return overlap_grad(pa, pb, ha, hb, eps, g, w)


def test_soft_step_is_the_clamped_smootherstep_and_its_derivative():
    """S(z / eps + 1/2) = 6t^5 - 15t^4 + 10t^3 (t clamped to [0, 1]), S(z) + S(-z) = 1, and
    dS/dz agrees with central differences."""
    for z in np.linspace(-0.4, 0.4, 801):
        t = min(max(z / EPS + 0.5, 0.0), 1.0)
        s, ds = _soft(z, EPS)
        assert abs(s - (6 * t**5 - 15 * t**4 + 10 * t**3)) <= 1e-14
        assert abs(s + _soft(-z, EPS)[0] - 1.0) <= 1e-14
        h = 1e-7
        fd = (_soft(z + h, EPS)[0] - _soft(z - h, EPS)[0]) / (2 * h)
        assert abs(ds - fd) <= 1e-5


def test_aligned_boxes_give_the_product_of_soft_overlaps():
    """Axis-aligned boxes: the integrand is separable and the clip region holds its whole
    support, so the area is the product of the two 1-D soft overlaps; with a small eps it
    tends to the rectangle overlap."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        hl_a, hw_a, hl_b, hw_b = rng.uniform(0.5, 3.0, 4)
        dx, dy = rng.uniform(-5, 5), rng.uniform(-3, 3)
        yaw = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        pa = np.array([[1.0, 2.0, yaw]])
        pb = np.array([[1.0 + c * dx - s * dy, 2.0 + s * dx + c * dy, yaw]])
        ha, hb = np.array([[hl_a, hw_a]]), np.array([[hl_b, hw_b]])
        eps = 1e-3
        area, _ = _area(pa, pb, ha, hb, eps=eps, nodes=24)
        ox = max(0.0, min(hl_a, dx + hl_b) - max(-hl_a, dx - hl_b))
        oy = max(0.0, min(hw_a, dy + hw_b) - max(-hw_a, dy - hw_b))
        # the eps/2 bands at the overlap's edges: the error is O(eps * perimeter)
        assert abs(area[0] - ox * oy) <= 4 * eps * (ox + oy + 2 * eps) + 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_gradient_matches_finite_differences(seed):
    """d area / d (ax, ay, ayaw, bx, by, byaw) against central differences of the kernel's
    own area, over random overlapping pairs at any relative heading."""
    rng = np.random.default_rng(seed)
    q = 60
    pa = np.column_stack([rng.uniform(-1, 1, q), rng.uniform(-1, 1, q), rng.uniform(-3, 3, q)])
    pb = pa + np.column_stack([rng.uniform(-3, 3, q), rng.uniform(-2, 2, q), rng.uniform(-3, 3, q)])
    ha = np.column_stack([rng.uniform(1.5, 2.5, q), rng.uniform(0.8, 1.1, q)])
    hb = np.column_stack([rng.uniform(1.5, 2.5, q), rng.uniform(0.8, 1.1, q)])
    area, grad = _area(pa, pb, ha, hb)
    assert (area > 0).sum() > q // 3
    h = 1e-6
    for k in range(6):
        dp = np.zeros((q, 6))
        dp[:, k] = h
        up, _ = _area(pa + dp[:, :3], pb + dp[:, 3:], ha, hb)
        dn, _ = _area(pa - dp[:, :3], pb - dp[:, 3:], ha, hb)
        fd = (up - dn) / (2 * h)
        np.testing.assert_allclose(grad[:, k], fd, rtol=1e-5, atol=1e-6)


def test_disjoint_boxes_have_zero_area_and_gradient():
    pa = np.array([[0.0, 0.0, 0.3]])
    pb = np.array([[20.0, 0.0, -1.0]])
    h = np.array([[2.0, 1.0]])
    area, grad = _area(pa, pb, h, h)
    assert area[0] == 0.0 and np.all(grad == 0.0)
