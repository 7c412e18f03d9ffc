"""Fractional operators against closed forms over 80 s at 1 kHz and 250 Hz.

Oracles: Gamma-function closed forms, Mittag-Leffler functions from ``pymittagleffler``
(Garrappa's algorithm), ``scipy.special.erfcx`` and ``scipy.integrate.quad``. Several
cases run as one multi-channel bank (per-channel orders) to keep the file fast;
``test_channels_match_scalar_runs`` shows that a bank equals independent scalar runs.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from pymittagleffler import mittag_leffler
from scipy.integrate import quad
from scipy.special import erfcx, loggamma

from fomav.fractional import CaputoDerivative, FractionalFilter, FractionalIntegral
from fomav.fractional.reference import gl_caputo, l1_caputo, pt_integral
from fomav.fractional.soe import log_abs_gamma, soe_error, soe_kernel

RATES = [1000, 250]
T_END = 80.0
TARGET = 1e-4


def ml(z: np.ndarray, a: float, b: float) -> np.ndarray:
    """Real Mittag-Leffler E_{a,b}(z)."""
    return np.real(mittag_leffler(np.asarray(z, dtype=float), a, b))


def grid(hz: int, t_end: float = T_END) -> tuple[float, np.ndarray]:
    dt = 1.0 / hz
    return dt, np.arange(round(t_end * hz) + 1) * dt


def run(op, xs: np.ndarray) -> np.ndarray:
    """Feed samples (N,) or (N, channels) through op.step, return the outputs."""
    return np.array([op.step(x) for x in xs])


def report(name: str, hz: int, errs) -> None:
    print(f"{name} @ {hz} Hz: max abs err " + ", ".join(f"{e:.2e}" for e in np.atleast_1d(errs)))


# --------------------------------------------------------------------------- closed forms


@pytest.mark.parametrize("hz", RATES)
@pytest.mark.parametrize("scheme", ["l1", "l1-2"])
def test_caputo_of_t(hz: int, scheme: str) -> None:
    """D^a t = t^(1-a)/Gamma(2-a); both schemes are exact for linear data, so only the
    SOE kernel error is left."""
    alphas = np.array([0.1, 0.5, 0.9])
    dt, t = grid(hz)
    y = run(CaputoDerivative(alphas, dt, 3, scheme=scheme), np.repeat(t[:, None], 3, 1))
    exact = t[:, None] ** (1 - alphas) / np.array([math.gamma(2 - a) for a in alphas])
    errs = np.abs(y - exact).max(axis=0)
    report(f"D^a t {scheme} a={alphas}", hz, errs)
    assert np.all(errs <= 1e-8)


@pytest.mark.parametrize("hz", RATES)
def test_integral_of_one_and_t(hz: int) -> None:
    """I^v 1 = t^v/Gamma(1+v), I^v t = t^(1+v)/Gamma(2+v); nu = 1 is the trapezoid rule."""
    nus = np.array([0.2, 0.7, 1.0, 0.2, 0.7, 1.0])
    dt, t = grid(hz)
    xs = np.column_stack([np.ones_like(t)] * 3 + [t] * 3)
    y = run(FractionalIntegral(nus, dt, 6), xs)
    k = np.array([0, 0, 0, 1, 1, 1])
    coef = np.array(
        [math.gamma(kk + 1) / math.gamma(kk + 1 + v) for kk, v in zip(k, nus, strict=True)]
    )
    exact = coef * t[:, None] ** (k + nus)
    errs = np.abs(y - exact).max(axis=0)
    report(f"I^v 1, I^v t v={nus}", hz, errs)
    assert np.all(errs <= 1e-7)


def dsin_exact(t: np.ndarray, a: float) -> np.ndarray:
    """D^a sin t = t^(1-a) E_{2,2-a}(-t^2)."""
    return t ** (1 - a) * ml(-(t**2), 2.0, 2.0 - a)


def test_dsin_oracle_matches_quadrature() -> None:
    """Cross-check the Mittag-Leffler oracle: D^a sin t = int_0^t cos(s)(t-s)^-a ds/Gamma(1-a)."""
    for a in (0.3, 0.8):
        for tt in (0.5, 7.0, 79.3):
            val, _ = quad(np.cos, 0.0, tt, weight="alg", wvar=(0.0, -a), limit=400)
            assert abs(val / math.gamma(1 - a) - dsin_exact(np.array([tt]), a)[0]) < 1e-9


def l1_truncation_bound(a: float, dt: float, max_u2: float) -> float:
    """Sun & Wu (2006) bound on the L1 truncation error:
    ((1-a)/12 + 2^(2-a)/(2-a) - (1 + 2^-a)) / Gamma(2-a) * max|u''| * dt^(2-a)."""
    c = ((1 - a) / 12 + 2 ** (2 - a) / (2 - a) - (1 + 2**-a)) / math.gamma(2 - a)
    return c * max_u2 * dt ** (2 - a)


@pytest.mark.parametrize("hz", RATES)
def test_caputo_of_sin(hz: int) -> None:
    """D^a sin t. L1-2 (the default) meets 1e-4 at both rates for all orders; plain L1 is
    O(dt^(2-a)) and stays within its theoretical truncation bound (which exceeds 1e-4
    at 250 Hz for a >~ 0.6)."""
    alphas = np.array([0.3, 0.5, 0.8, 0.95])
    dt, t = grid(hz)
    xs = np.repeat(np.sin(t)[:, None], 4, 1)
    exact = np.column_stack([dsin_exact(t, a) for a in alphas])
    e12 = np.abs(run(CaputoDerivative(alphas, dt, 4), xs) - exact).max(axis=0)
    e1 = np.abs(run(CaputoDerivative(alphas, dt, 4, scheme="l1"), xs) - exact).max(axis=0)
    report(f"D^a sin t l1-2 a={alphas}", hz, e12)
    report(f"D^a sin t l1   a={alphas}", hz, e1)
    assert np.all(e12 <= TARGET)
    bounds = np.array([l1_truncation_bound(a, dt, 1.0) for a in alphas])
    assert np.all(e1 <= bounds + 1e-8)


@pytest.mark.parametrize("hz", RATES)
def test_caputo_of_constant_is_zero(hz: int) -> None:
    dt, t = grid(hz, 10.0)
    for scheme in ("l1", "l1-2"):
        y = run(CaputoDerivative([0.2, 0.9], dt, 2, scheme=scheme), np.full((len(t), 2), 3.7))
        assert np.all(y == 0.0)


def solve_relaxation(alpha: float, a: float, y0: float, dt: float, n: int, scheme: str):
    """D^alpha y = -a y, y(0) = y0, implicit in y_n through CaputoDerivative.affine()."""
    d = CaputoDerivative(alpha, dt, scheme=scheme)
    y = np.empty(n)
    y[0] = y0
    d.step(y0)
    for k in range(1, n):
        gain, offset = d.affine()
        y[k] = -offset / (gain + a)
        d.step(y[k])
    return y


def relaxation_exact(alpha: float, a: float, y0: float, t: np.ndarray) -> np.ndarray:
    if alpha == 0.5:
        return y0 * erfcx(a * np.sqrt(t))
    return y0 * ml(-a * t**alpha, alpha, 1.0)


@pytest.mark.parametrize("scheme", ["l1-2", "l1"])
@pytest.mark.parametrize("alpha,a,y0", [(0.5, 1.0, 1.0), (0.8, 2.0, -1.5)])
def test_relaxation(alpha: float, a: float, y0: float, scheme: str) -> None:
    """D^a y = -a y -> y0 E_a(-a t^a) (erfcx for a = 1/2).

    The solution behaves like y0 (1 - a t^alpha/Gamma(1+alpha)) at t -> 0, so any
    uniform-step L1-type scheme has an O(dt^alpha) error in the first steps (Stynes,
    O'Riordan & Gracia 2017); the 1e-4 target is NOT met there. Asserted here: the
    error after 10 s is within 1e-4 at both rates, and the early error shrinks at the
    order alpha when the step is halved (both measured and printed)."""
    early = {}
    for hz in (1000, 250, 500):
        dt, t = grid(hz)
        err = np.abs(solve_relaxation(alpha, a, y0, dt, len(t), scheme) - relaxation_exact(
            alpha, a, y0, t))
        early[hz] = err[1]
        late = err[t >= 10.0].max()
        print(f"relax {scheme} a={alpha} @ {hz} Hz: max {err.max():.2e} (t=dt), "
              f"t>=1 {err[t >= 1.0].max():.2e}, t>=10 {late:.2e}")
        assert late <= TARGET
        assert err.max() <= 0.1
    order = math.log2(early[500] / early[1000])
    print(f"relax {scheme} a={alpha}: first-step error order {order:.2f} (theory {alpha})")
    assert abs(order - alpha) < 0.15


@pytest.mark.parametrize("hz", RATES)
def test_filter_step_response(hz: int) -> None:
    """s^(l-1)/(s^l + T) step response = t E_{l,2}(-T t^l) (its Laplace transform is
    s^(l-2)/(s^l+T)); l = 1 is the lag (1 - e^-Tt)/T."""
    lams = np.array([0.3, 0.5, 0.8, 1.0])
    Ts = np.array([1.0, 1.0, 5.0, 2.0])
    dt, t = grid(hz)
    y = run(FractionalFilter(lams, Ts, dt, 4), np.ones((len(t), 4)))
    exact = np.column_stack(
        [t * ml(-T * t**lam, lam, 2.0) for lam, T in zip(lams[:3], Ts[:3], strict=True)]
        + [-np.expm1(-Ts[3] * t) / Ts[3]]
    )
    exact[0] = 0.0
    errs = np.abs(y - exact).max(axis=0)
    report(f"filter step l={lams} T={Ts}", hz, errs)
    assert np.all(errs <= TARGET)


def test_filter_lambda_one_is_tustin_lag() -> None:
    """l = 1: exactly the trapezoid (Tustin) discretisation of U' + T U = e, written
    here independently as a one-line recursion."""
    dt, T = 1e-3, 3.0
    t = np.arange(20001) * dt
    e = np.sign(np.sin(2.3 * t)) + 0.4 * np.cos(17 * t)
    y = run(FractionalFilter(1.0, T, dt), e)
    u = np.zeros_like(e)
    c = 0.5 * T * dt
    for k in range(1, len(e)):
        u[k] = ((1 - c) * u[k - 1] + 0.5 * dt * (e[k] + e[k - 1])) / (1 + c)
    assert np.max(np.abs(y - u)) <= 1e-12


# --------------------------------------------------------------------------- structure


def test_convergence_orders() -> None:
    """Observed order when halving dt (max error on [0, 2] s): L1 ~ 2-a, L1-2 ~ 3-a on
    sin t; product trapezoid ~ 2 on I^v cos t = t^v E_{2,1+v}(-t^2)."""
    hzs = [250, 500, 1000, 2000]
    for a in (0.3, 0.7):
        for scheme, theory in (("l1", 2 - a), ("l1-2", 3 - a)):
            errs = []
            for hz in hzs:
                dt, t = grid(hz, 2.0)
                y = run(CaputoDerivative(a, dt, scheme=scheme), np.sin(t))
                errs.append(np.abs(y - dsin_exact(t, a)).max())
            orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
            print(f"order {scheme} a={a}: {np.round(orders, 3)} (theory {theory:.2f})")
            assert abs(orders[-1] - theory) < 0.15
    for v in (0.3, 0.7):
        errs = []
        for hz in hzs:
            dt, t = grid(hz, 2.0)
            y = run(FractionalIntegral(v, dt), np.cos(t))
            errs.append(np.abs(y - t**v * ml(-(t**2), 2.0, 1.0 + v)).max())
        orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        print(f"order product trapezoid v={v}: {np.round(orders, 3)} (theory 2)")
        assert abs(orders[-1] - 2.0) < 0.15


def test_channels_match_scalar_runs() -> None:
    """A 3-channel bank with per-channel parameters equals three scalar operators."""
    dt = 1e-3
    t = np.arange(3000) * dt
    xs = np.column_stack([np.sin(3 * t), np.sign(np.cos(5 * t)), t**2])
    orders = [0.2, 0.5, 0.9]
    ts = [1.0, 4.0, 0.5]
    cases = [
        (CaputoDerivative(orders, dt, 3), [CaputoDerivative(o, dt) for o in orders]),
        (CaputoDerivative(orders, dt, 3, scheme="l1"),
         [CaputoDerivative(o, dt, scheme="l1") for o in orders]),
        (FractionalIntegral([0.4, 1.0, 0.75], dt, 3),
         [FractionalIntegral(o, dt) for o in (0.4, 1.0, 0.75)]),
        (FractionalFilter([0.6, 1.0, 0.9], ts, dt, 3),
         [FractionalFilter(o, T, dt) for o, T in zip((0.6, 1.0, 0.9), ts, strict=True)]),
    ]
    for bank, singles in cases:
        out = run(bank, xs)
        assert out.shape == xs.shape
        for ch, op in enumerate(singles):
            single = run(op, xs[:, ch])
            assert single.dtype == float and isinstance(op.step(0.0), float)
            np.testing.assert_allclose(out[:, ch], single, rtol=1e-12, atol=1e-13)


def test_soe_against_full_memory_reference() -> None:
    """On a short run the SOE operators equal the full-memory L1 / product trapezoid
    (same discretisation, exact weights) to the kernel tolerance; GL (first order)
    is an independent, coarser cross-check."""
    dt = 1e-3
    t = np.arange(6001) * dt
    rng = np.random.default_rng(7)
    u = np.sin(2 * t) + 0.3 * np.cumsum(rng.standard_normal(len(t))) * math.sqrt(dt)
    for a in (0.25, 0.75):
        y = run(CaputoDerivative(a, dt, scheme="l1"), u)
        ref = l1_caputo(u, a, dt)
        assert np.max(np.abs(y - ref)) <= 1e-8 * max(1.0, np.abs(ref).max())
        smooth = np.sin(2 * t)
        gl = gl_caputo(smooth, a, dt)
        l1 = run(CaputoDerivative(a, dt, scheme="l1"), smooth)
        assert np.max(np.abs(gl - l1)[1:]) < 0.05  # different schemes, same operator
    for v in (0.3, 1.0):
        y = run(FractionalIntegral(v, dt), u)
        ref = pt_integral(u, v, dt)
        assert np.max(np.abs(y - ref)) <= 1e-8 * max(1.0, np.abs(ref).max())


def test_composition_is_plain_integral() -> None:
    """NOTES item 7: I^(1-b)(I^b f) = int f dt, shown with the operators in series on
    f = cos t (integral sin t), over 80 s. The intermediate signal I^b cos t ~ t^b is
    not smooth at 0, so the product trapezoid loses accuracy in the first steps, and a
    plain integral never forgets that error: the composition is first order in dt
    (measured ~0.28 dt, i.e. 2.8e-4 at 1 kHz, 1.1e-3 at 250 Hz for b = 0.3), not 1e-4.
    Asserted: first-order convergence to int f for every b, so b cancels as dt -> 0."""
    betas = np.array([0.3, 0.5, 0.8])
    errs = {}
    for hz in (250, 500, 1000):
        dt, t = grid(hz)
        inner = FractionalIntegral(betas, dt, 3)
        outer = FractionalIntegral(1.0 - betas, dt, 3)
        y = np.array([outer.step(inner.step(np.full(3, c))) for c in np.cos(t)])
        errs[hz] = np.abs(y - np.sin(t)[:, None]).max(axis=0)
        report(f"I^(1-b) I^b cos - sin b={betas}", hz, errs[hz])
        assert np.all(errs[hz] <= 0.5 * dt)
    order = np.log2(errs[500] / errs[1000])
    print(f"composition order b={betas}: {np.round(order, 2)}")
    assert np.all(order > 0.9)


def test_reset_forgets_history() -> None:
    dt = 1e-3
    xs = np.sin(np.arange(2000) * dt * 4)
    for op in (CaputoDerivative(0.4, dt), FractionalIntegral(0.6, dt),
               FractionalFilter(0.7, 2.0, dt)):
        first = run(op, xs)
        op.step(5.0)
        op.reset()
        assert op.steps == 0
        np.testing.assert_array_equal(run(op, xs), first)


def test_soe_kernel_tolerance() -> None:
    """The SOE meets its relative tolerance on [dt, t_max] (checked on a finer grid than
    the construction's) and beta = 0 is the exact single term."""
    for beta in (0.05, 0.5, 0.95):
        for tol in (1e-6, 1e-9):
            s, w = soe_kernel(beta, 1e-3, 1e4, tol)
            assert soe_error(s, w, beta, np.geomspace(1e-3, 1e4, 30011)) <= tol
    s, w = soe_kernel(0.0, 1e-3, 1e4, 1e-9)
    assert s.tolist() == [0.0] and w.tolist() == [1.0]


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: CaputoDerivative(1.0, 1e-3), r"order must be in \(0, 1\)"),
        (lambda: CaputoDerivative(0.0, 1e-3), r"order must be in \(0, 1\)"),
        (lambda: CaputoDerivative([0.5, 1.2], 1e-3, 2), r"order must be in .* got 1.2"),
        (lambda: CaputoDerivative(float("nan"), 1e-3), "order must be finite"),
        (lambda: CaputoDerivative(0.5, 1e-3, scheme="l2"), "scheme must be"),
        (lambda: FractionalIntegral(1.5, 1e-3), r"order must be in \(0, 1\]"),
        (lambda: FractionalIntegral(0.5, 0.0), "dt must be a finite number > 0"),
        (lambda: FractionalIntegral(0.5, -1e-3), "dt must be"),
        (lambda: FractionalIntegral([0.5, 0.6], 1e-3), r"order has shape \(2,\) but channels=1"),
        (lambda: FractionalIntegral(0.5, 1e-3, 0), "channels must be a positive integer"),
        (lambda: FractionalIntegral("x", 1e-3), "order must be a number"),
        (lambda: FractionalFilter(0.5, -1.0, 1e-3), "T must be >= 0"),
        (lambda: FractionalFilter(0.0, 1.0, 1e-3), r"lam must be in \(0, 1\]"),
        (lambda: FractionalFilter(0.5, 1.0, 1e-3, tol=0.5), "tol must be"),
        (lambda: FractionalFilter(0.5, 1.0, 1e-3, t_max=1e-4), "t_max must exceed dt"),
    ],
)
def test_bad_arguments(make, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_inputs() -> None:
    op = CaputoDerivative([0.3, 0.6], 1e-3, 2)
    with pytest.raises(ValueError, match=r"expected input of shape \(2,\), got shape \(3,\)"):
        op.step([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="expected 2 input values, got a scalar"):
        op.step(1.0)
    with pytest.raises(ValueError, match="input must be finite"):
        op.step([1.0, float("nan")])
    assert op.steps == 0  # rejected samples leave the history untouched
    scalar = FractionalIntegral(0.5, 1e-3)
    assert isinstance(scalar.step(1.0), float)
    out = scalar.step(np.array([1.0]))
    assert isinstance(out, np.ndarray) and out.shape == (1,)


def test_log_abs_gamma_against_scipy() -> None:
    """The SOE's own log|Γ| (the FC starts without scipy) agrees with scipy's loggamma."""
    worst = 0.0
    for x in np.linspace(0.01, 3.0, 30):
        for y in (0.0, 0.1, 1.0, 7.0, 60.0, 600.0, 6e3, 6e4):
            ref = float(loggamma(complex(x, y)).real)
            worst = max(worst, abs(log_abs_gamma(complex(x, y)) - ref) / max(1.0, abs(ref)))
    assert worst < 1e-13


def test_soe_kernels_kept_on_disk_are_the_built_ones(tmp_path, monkeypatch) -> None:
    """The disk cache gives back the built kernel bit for bit; a corrupt entry is built
    again and replaced; a cache that cannot be written changes nothing."""
    from fomav.fractional import soe

    args = (0.3, 1e-3, 1e4, 1e-9)
    built = soe._soe_build(*args)
    monkeypatch.setenv(soe.CACHE_ENV, str(tmp_path / "cache"))
    cached = soe._soe_cached.__wrapped__  # this process's memory aside
    assert cached(*args) == built  # built, and kept
    path = soe._cache_path(*args)
    assert path is not None and path.exists()
    assert soe._read_kernel(path) == built
    out = subprocess.run([sys.executable, "-c", "import json; from fomav.fractional import soe;"
                          f" print(json.dumps(soe._soe_cached{args!r}))"],
                         capture_output=True, text=True, check=True,
                         env={**os.environ, soe.CACHE_ENV: str(tmp_path / "cache")})
    assert tuple(map(tuple, json.loads(out.stdout))) == built  # another process reads it
    for junk in ("", "{", '{"s": [], "w": []}', '{"s": ["0x1p+0"], "w": ["nan"]}', "[1, 2]"):
        path.write_text(junk)
        assert cached(*args) == built
        assert soe._read_kernel(path) == built
    monkeypatch.setenv(soe.CACHE_ENV, str(tmp_path / "a-file"))
    (tmp_path / "a-file").write_text("not a folder")
    assert cached(*args) == built


def test_a_new_cache_folder_removes_other_versions_untouched_for_a_week(tmp_path,
                                                                        monkeypatch) -> None:
    from fomav.fractional import soe

    root = tmp_path / "cache"
    stale, recent, other = root / "soe-1-1", root / "soe-2-2", root / "not-soe"
    for d in (stale, recent, other):
        d.mkdir(parents=True)
        (d / "k.json").write_text("{}")
    week_ago = time.time() - soe.CACHE_KEEP_S - 60
    for d in (stale, other):
        os.utime(d, (week_ago, week_ago))
    monkeypatch.setenv(soe.CACHE_ENV, str(root))
    args = (0.4, 1e-3, 1e4, 1e-9)
    assert soe._soe_cached.__wrapped__(*args) == soe._soe_build(*args)
    path = soe._cache_path(*args)
    assert path is not None and path.exists()
    assert not stale.exists()  # another version, untouched for a week
    assert recent.exists() and other.exists()  # recent, or not the cache's
    os.utime(path.parent, (week_ago, week_ago))
    assert soe._soe_cached.__wrapped__(*args) == soe._soe_build(*args)  # read, not made
    assert path.exists() and recent.exists()
