"""Wind (sim/wind.py): drag on the airspeed, the 1-cos gust, Dryden turbulence statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.disturbances import parse_disturbances
from sim.errors import SimConfigError
from sim.model import Quadrotor
from sim.rotors import hover_command
from sim.vehicle import load_vehicle
from sim.wind import FT, KNOT, dryden_parameters, mean_wind

P = load_vehicle()
HOVER = [hover_command(P)] * 4
K_DRAG = P.drag_xyz[0] / P.mass  # ϑ_x/m, 1/s


def _wind(entries, seed=0):
    return parse_disturbances(entries, "w.yaml", P, seed=seed)


def test_constant_wind_is_drag_on_the_airspeed():
    """−ϑ/m (v − w): at rest the wind pushes with ϑ/m·w; moving with the air there is no drag."""
    ds = _wind([{"type": "wind_constant", "velocity": [3.0, -2.0, 0.5], "start": 1.0}])
    quad = Quadrotor(P, pos=(0, 0, 5))
    assert ds.apply(quad, 0.5) == (0.0,) * 6 and quad.wind == (0.0, 0.0, 0.0)
    d = ds.apply(quad, 1.0)
    assert quad.wind == (3.0, -2.0, 0.5)
    assert d[:3] == pytest.approx((K_DRAG * 3.0, -K_DRAG * 2.0, P.drag_xyz[2] / P.mass * 0.5))
    quad.step(1e-3, HOVER, d)
    a = quad.accel()
    v = quad.vel
    expected = [P.drag_xyz[i] / P.mass * (w - v[i]) for i, w in enumerate((3.0, -2.0, 0.5))]
    assert a[0] == pytest.approx(expected[0], rel=1e-9)
    assert a[1] == pytest.approx(expected[1], rel=1e-9)
    assert a[2] == pytest.approx(expected[2], abs=1e-9)  # hover thrust cancels g
    # Moving with the air: no drag at all.
    drift = Quadrotor(P, pos=(0, 0, 5), vel=(3.0, -2.0, 0.5))
    drift.step(1e-3, HOVER, ds.apply(drift, 1.0))
    assert drift.accel() == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_drag_uses_the_current_mass():
    ds = _wind([{"type": "wind_constant", "velocity": [4.0, 0, 0]},
                {"type": "payload_drop", "start": 2.0, "mass": 0.086}])
    quad = Quadrotor(P)
    assert ds.apply(quad, 0.0)[0] == pytest.approx(P.drag_xyz[0] / P.mass * 4.0)
    assert ds.apply(quad, 2.0)[0] == pytest.approx(P.drag_xyz[0] / (P.mass - 0.086) * 4.0)


def test_speed_and_from_are_meteorological():
    """From the west (270°) the air moves east: NWU y < 0; from the north it moves south."""
    west = _wind([{"type": "wind_constant", "speed": 5.0, "from": 270}]).wind.velocity(0.0)
    north = _wind([{"type": "wind_constant", "speed": 5.0}]).wind.velocity(0.0)
    assert west == pytest.approx((0.0, -5.0, 0.0), abs=1e-12)
    assert north == pytest.approx((-5.0, 0.0, 0.0), abs=1e-12)


def test_gust_shape_mil_and_bump():
    """MIL-F-8785C 1 − cos: w_m/2 (1 − cos(π Δt/rise)), then held; 'bump' comes back down."""
    mil = _wind([{"type": "wind_gust", "amplitude": [4.0, 0, 0], "start": 2.0, "rise": 0.5,
                  "end": 10.0}]).wind
    bump = _wind([{"type": "wind_gust", "speed": 2.0, "from": 180, "start": 2.0, "rise": 0.5,
                   "shape": "bump"}]).wind
    for dt, f in ((0.0, 0.0), (0.125, 0.5 * (1 - math.cos(math.pi / 4))), (0.25, 0.5),
                  (0.5, 1.0), (3.0, 1.0)):
        assert mil.velocity(2.0 + dt)[0] == pytest.approx(4.0 * f, abs=1e-12)
    assert mil.velocity(1.999) == (0.0, 0.0, 0.0) and mil.velocity(10.0) == (0.0, 0.0, 0.0)
    for dt, f in ((0.25, 0.5), (0.5, 1.0), (0.75, 0.5), (1.0, 0.0), (5.0, 0.0)):
        assert bump.velocity(2.0 + dt)[0] == pytest.approx(2.0 * f, abs=1e-12)  # from south


def test_mil_f_8785c_parameters():
    """At 1000 ft every scale is h and every σ is 0.1 W20; below, the fitted formulas."""
    w20 = 30 * KNOT
    top = dryden_parameters(w20, 1000 * FT)
    for ax in "uvw":
        assert top[f"sigma_{ax}"] == pytest.approx(0.1 * w20)
        assert top[f"L_{ax}"] == pytest.approx(1000 * FT)
    low = dryden_parameters(w20, 50 * FT)
    k = 0.177 + 0.000823 * 50
    assert low["L_w"] == pytest.approx(50 * FT)
    assert low["L_u"] == pytest.approx(50 / k**1.2 * FT)
    assert low["sigma_u"] == pytest.approx(0.1 * w20 / k**0.4)
    assert low["sigma_u"] > low["sigma_w"] and low["L_u"] > low["L_w"]
    assert dryden_parameters(w20, 0.5) == dryden_parameters(w20, 10 * FT)  # clamped at 10 ft
    assert mean_wind(w20, 20 * FT) == pytest.approx(w20)  # the profile passes W20 at 20 ft
    assert mean_wind(w20, 100 * FT) > w20


def _autocorr(y: np.ndarray, lag: int) -> float:
    y = y - y.mean()
    return float(np.mean(y[:-lag] * y[lag:]) / np.var(y))


def test_dryden_statistics_over_a_long_seeded_run():
    """σ² and the correlation functions of MIL-F-8785C within the estimator's error.

    u: R(Δt) = e^{−Δt/τ}; v, w: R(Δt) = (1 − Δt/(2τ)) e^{−Δt/τ}, τ = L/V. With a run
    of T ≈ 2000 τ the standard error of these estimates is ~ √(2τ/T) ≈ 0.03.
    """
    ds = _wind([{"type": "dryden", "w20": 10.0, "altitude": 10.0, "from": 0.0,
                 "airspeed": 20.0, "mean": False}], seed=7)
    dry = ds.wind.entries[0]
    tau_u, tau_v, tau_w = dry.tau
    h = dry.axes[0].h
    n = int(2000 * tau_u / h)
    t = np.arange(n) * h
    uvw = np.array([dry.turbulence(v) for v in t])
    p = dry.params
    print(f"\nDryden: τ = {tau_u:.3f}, {tau_v:.3f}, {tau_w:.3f} s; σ = {p['sigma_u']:.3f}, "
          f"{p['sigma_w']:.3f} m/s; measured σ = {uvw.std(axis=0).round(3)}")
    for i, ax in enumerate("uvw"):
        assert uvw[:, i].std() == pytest.approx(p[f"sigma_{ax}"], rel=0.1), ax
    lag_u = round(tau_u / h)
    assert _autocorr(uvw[:, 0], lag_u) == pytest.approx(math.exp(-1.0), abs=0.08)
    for i, tau in ((1, tau_v), (2, tau_w)):
        for mult in (0.5, 1.0, 2.0):
            lag = round(mult * tau / h)
            theory = (1 - mult / 2) * math.exp(-mult)
            assert _autocorr(uvw[:, i], lag) == pytest.approx(theory, abs=0.08), (i, mult)
    # The three components are independent.
    assert abs(np.corrcoef(uvw[:, 0], uvw[:, 2])[0, 1]) < 0.1


def test_dryden_is_deterministic_per_seed_and_read_order():
    entry = [{"type": "dryden", "intensity": "moderate", "altitude": 5.0, "from": 90}]
    a, b, c = _wind(entry, seed=3).wind, _wind(entry, seed=3).wind, _wind(entry, seed=4).wind
    t = np.arange(0.0, 60.0, 0.05)
    va = a.sample(t)
    assert np.array_equal(va, b.sample(t))
    assert not np.allclose(va, c.sample(t))
    # Reading backwards (a plot after a run) restarts the generator: the same function of t.
    assert np.array_equal(a.sample(t[::-1])[::-1], va)
    # Mean wind from the east (90°): the air moves west, NWU +y; the mean is in the samples.
    mean = a.entries[0].mean_speed
    assert a.entries[0].mean == pytest.approx((0.0, mean, 0.0), abs=1e-12)
    assert va[:, 1].mean() == pytest.approx(mean, abs=2.5 * a.entries[0].params["sigma_v"])


@pytest.mark.parametrize(("entry", "message"), [
    ({"type": "wind_constant"}, "disturbances[0].velocity: missing"),
    ({"type": "wind_constant", "velocity": [1, 2]}, "velocity: must be a list of 3 numbers"),
    ({"type": "wind_constant", "velocity": [1, 2, 3], "speed": 2},
     "velocity: give either a vector or speed and from"),
    ({"type": "wind_constant", "velocity": [1, "x", 3]}, "velocity.1: must be a number"),
    ({"type": "wind_gust", "amplitude": [1, 0, 0]}, "disturbances[0].rise: missing"),
    ({"type": "wind_gust", "amplitude": [1, 0, 0], "rise": 0}, "rise: must be > 0 s"),
    ({"type": "wind_gust", "amplitude": [1, 0, 0], "rise": 1, "shape": "square"},
     "shape: must be one of mil, bump"),
    ({"type": "dryden"}, "w20: give exactly one of w20"),
    ({"type": "dryden", "intensity": "extreme"}, "intensity: must be one of light, moderate"),
    ({"type": "dryden", "w20": 5, "altitude": 400}, "altitude: must be in (0, 304.8] m"),
    ({"type": "dryden", "w20": 5, "airspeed": -1}, "airspeed: must be > 0 m/s"),
    ({"type": "dryden", "w20": 5, "axis": "x"}, "disturbances[0].axis: unknown key"),
    ({"type": "wind_constant", "velocity": [1, 0, 0], "start": 3, "end": 1},
     "end: must be greater than start"),
])
def test_bad_wind_entries_are_one_line(entry, message):
    with pytest.raises(SimConfigError) as err:
        _wind([entry])
    text = str(err.value)
    assert text.startswith("w.yaml: disturbances[0]") and message in text and "\n" not in text
