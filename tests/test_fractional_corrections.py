"""Lubich-type starting corrections (``corrections=m``) of the fractional operators.

Closed forms as in test_fractional.py (Mittag-Leffler / erfcx relaxation, Gamma-function
powers, D^a sin t); 80 s at 1 kHz and 250 Hz.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_fractional import dsin_exact, grid, relaxation_exact, report, run

from fomav.fractional import CaputoDerivative, FractionalIntegral

RATES = [1000, 250]
TARGET = 1e-4


def solve_relaxation(alpha: float, a: float, y0: float, dt: float, n: int, m: int):
    """D^alpha y = -a y, y(0) = y0: the first q samples together from start_system()
    (Lubich's starting values), then one implicit step at a time through affine()."""
    d = CaputoDerivative(alpha, dt, corrections=m)
    y = np.empty(n)
    y[0] = y0
    d.step(y0)
    k0 = 1
    if m:
        g, h = d.start_system()  # outputs at steps 1..q = g @ y[1..q] + h
        q = len(h)
        y[1 : q + 1] = np.linalg.solve(g + a * np.eye(q), -h)
        for k in range(1, q + 1):
            d.step(y[k])
        k0 = q + 1
    for k in range(k0, n):
        gain, offset = d.affine()
        y[k] = -offset / (gain + a)
        d.step(y[k])
    return y


@pytest.mark.parametrize("hz", RATES)
@pytest.mark.parametrize("alpha,a,y0", [(0.5, 1.0, 1.0), (0.8, 2.0, -1.5), (0.3, 1.0, 1.0)])
def test_relaxation_with_corrections(hz: int, alpha: float, a: float, y0: float) -> None:
    """With two corrections the whole 80 s (t = dt included) is within 1e-4; without,
    the first step is off by O(dt^alpha) (measured side by side)."""
    dt, t = grid(hz)
    exact = relaxation_exact(alpha, a, y0, t)
    err0 = np.abs(solve_relaxation(alpha, a, y0, dt, len(t), 0) - exact)
    err2 = np.abs(solve_relaxation(alpha, a, y0, dt, len(t), 2) - exact)
    print(f"relax a={alpha} @ {hz} Hz: corrections=0 max {err0.max():.2e}, "
          f"corrections=2 max {err2.max():.2e} (t>=1 {err2[t >= 1].max():.2e})")
    assert err2.max() <= TARGET
    assert err2.max() <= 0.01 * err0.max()


def test_relaxation_first_steps_converge_faster() -> None:
    """Halving dt: the max error with corrections=2 falls by more than 2^alpha (the
    uncorrected rate); printed for the docs."""
    alpha, a, y0 = 0.5, 1.0, 1.0
    errs = {}
    for hz in (250, 500, 1000):
        dt, t = grid(hz, 2.0)
        errs[hz] = np.abs(solve_relaxation(alpha, a, y0, dt, len(t), 2)
                          - relaxation_exact(alpha, a, y0, t)).max()
    orders = [math.log2(errs[250] / errs[500]), math.log2(errs[500] / errs[1000])]
    print(f"relax corrections=2 a=0.5: observed orders {np.round(orders, 2)}")
    assert min(orders) > alpha + 1.0


@pytest.mark.parametrize("hz", RATES)
def test_composition_with_corrections(hz: int) -> None:
    """I^(1-b)(I^b cos) = sin: the outer integral corrected for its input's t^b start
    (exponent=b) meets 1e-4 at both rates (uncorrected: first order, 2.8e-4 at 1 kHz)."""
    betas = np.array([0.3, 0.5, 0.8])
    dt, t = grid(hz)
    inner = FractionalIntegral(betas, dt, 3)
    outer = FractionalIntegral(1.0 - betas, dt, 3, corrections=1, exponent=betas)
    y = np.array([outer.step(inner.step(np.full(3, c))) for c in np.cos(t)])
    errs = np.abs(y - np.sin(t)[:, None]).max(axis=0)
    report(f"I^(1-b) I^b cos - sin, corrections=1, b={betas}", hz, errs)
    assert np.all(errs <= TARGET)


@pytest.mark.parametrize("hz", RATES)
def test_smooth_data_not_harmed(hz: int) -> None:
    """Causal corrections on smooth data. The first q - 1 = 2 outputs read the first
    differences as t^a, t^2a (a transient, printed); from step q = 3 on D^a t is exact
    again and D^a sin t, I^v 1, I^v t stay within 1e-4 (ratio to the plain error printed)."""
    alphas = np.array([0.3, 0.5, 0.8, 0.95])
    dt, t = grid(hz)
    lin = run(CaputoDerivative(alphas, dt, 4, corrections=2), np.repeat(t[:, None], 4, 1))
    exact_lin = t[:, None] ** (1 - alphas) / np.array([math.gamma(2 - a) for a in alphas])
    assert np.abs(lin - exact_lin)[3:].max() <= 1e-8
    xs = np.repeat(np.sin(t)[:, None], 4, 1)
    exact = np.column_stack([dsin_exact(t, a) for a in alphas])
    e0 = np.abs(run(CaputoDerivative(alphas, dt, 4), xs) - exact)
    e2 = np.abs(run(CaputoDerivative(alphas, dt, 4, corrections=2), xs) - exact)
    report(f"D^a sin t corrections=0 a={alphas}", hz, e0.max(axis=0))
    report(f"D^a sin t corrections=2, steps >= 3, a={alphas}", hz, e2[3:].max(axis=0))
    report(f"D^a sin t corrections=2, steps 1-2 (transient), a={alphas}", hz,
           e2[1:3].max(axis=0))
    assert np.all(e2[3:].max(axis=0) <= TARGET)
    nus = np.array([0.2, 0.7, 0.2, 0.7])
    y = run(FractionalIntegral(nus, dt, 4, corrections=1),
            np.column_stack([np.ones_like(t)] * 2 + [t] * 2))
    k = np.array([0, 0, 1, 1])
    coef = np.array([math.gamma(kk + 1) / math.gamma(kk + 1 + v) for kk, v in zip(k, nus,
                                                                           strict=True)])
    assert np.abs(y - coef * t[:, None] ** (k + nus))[2:].max() <= 1e-7


def test_exact_on_the_powers() -> None:
    """The corrected operators reproduce D^a / I^v of 1 + t - 2 t^g + 0.7 t^(2g) (closed
    form) at every step from q on, and at steps 1..q through start_system()."""
    dt, n = 1e-3, 3000
    t = np.arange(n) * dt
    for op_cls, order, g, sign in ((CaputoDerivative, 0.6, 0.6, -1), (FractionalIntegral, 0.4,
                                                                       0.3, 1)):
        powers = [(1.0, 1.0), (-2.0, g), (0.7, 2 * g)]
        u = 1.0 + sum(c * t**s for c, s in powers)
        exact = sum(c * math.gamma(s + 1) / math.gamma(s + 1 + sign * order)
                    * t ** (s + sign * order) for c, s in powers)
        if op_cls is FractionalIntegral:
            exact = exact + t**order / math.gamma(1 + order)
        op = op_cls(order, dt, corrections=2, exponent=g)
        y0 = op.step(u[0])
        gmat, h = op.start_system()
        q = len(h)
        np.testing.assert_allclose(gmat @ u[1 : q + 1] + h, exact[1 : q + 1], atol=1e-8)
        y = np.array([y0] + [op.step(x) for x in u[1:]])
        err = np.abs(y - exact)[q:]
        plain = np.abs(run(op_cls(order, dt), u) - exact)[q:]
        print(f"{op_cls.__name__}: corrected {err.max():.1e}, plain {plain.max():.1e}")
        assert err.max() <= 1e-8 < plain.max()


def test_affine_predicts_step_and_reset() -> None:
    """affine() is still the next step's gain*x + offset with corrections (also in the
    first q steps, where the newest sample enters the correction); reset forgets them."""
    dt = 1e-3
    rng = np.random.default_rng(3)
    xs = rng.standard_normal((400, 2))
    for op in (CaputoDerivative([0.4, 0.7], dt, 2, corrections=2),
               FractionalIntegral([0.4, 1.0], dt, 2, corrections=1, exponent=0.3)):
        first = []
        for x in xs:
            gain, offset = op.affine()
            y = op.step(x)
            np.testing.assert_allclose(y, gain * x + offset, rtol=1e-12, atol=1e-12)
            first.append(y)
        op.reset()
        np.testing.assert_array_equal(run(op, xs), np.array(first))


def test_zero_corrections_is_the_plain_scheme() -> None:
    """corrections=0 builds no correction and gives the default operator's outputs
    bit for bit (the default is 0)."""
    dt = 1e-3
    xs = np.sin(np.arange(3000) * dt * 5)
    for make in (lambda **k: CaputoDerivative(0.5, dt, **k),
                 lambda **k: CaputoDerivative(0.5, dt, scheme="l1", **k),
                 lambda **k: FractionalIntegral(0.7, dt, **k)):
        op = make(corrections=0)
        assert op._corr is None and op.corrections == 0
        np.testing.assert_array_equal(run(op, xs), run(make(), xs))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: CaputoDerivative(0.5, 1e-3, corrections=-1), r"corrections must be in 0\.\.4"),
        (lambda: CaputoDerivative(0.5, 1e-3, corrections=5), r"corrections must be in 0\.\.4"),
        (lambda: CaputoDerivative(0.5, 1e-3, corrections=1.5), "corrections must be an integer"),
        (lambda: CaputoDerivative(0.5, 1e-3, corrections=True), "corrections must be an int"),
        (lambda: CaputoDerivative(0.5, 1e-3, corrections=3), r"t\^2\.5, not below .* <= 2"),
        (lambda: CaputoDerivative(0.5, 1e-3, corrections=1, exponent=0.0),
         r"exponent must be in \(0, 2\]"),
        (lambda: FractionalIntegral(1.0, 1e-3, corrections=1), "only integer powers"),
        (lambda: FractionalIntegral([0.5, 0.6], 1e-3, 2, corrections=1, exponent=[0.3]),
         r"exponent has shape \(1,\) but channels=2"),
    ],
)
def test_bad_arguments(make, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_start_system_misuse() -> None:
    with pytest.raises(ValueError, match="needs corrections > 0"):
        op = CaputoDerivative(0.5, 1e-3)
        op.step(1.0)
        op.start_system()
    op = CaputoDerivative(0.5, 1e-3, corrections=1)
    with pytest.raises(ValueError, match="must follow the first sample; 0 taken"):
        op.start_system()
