"""Disturbance entries (sim/disturbances.py) and the vehicle's margins against the paper's.

The paper's scenario disturbances, eqs. (101)-(104), are written here as entry
lists exactly as a scenario file holds them (eq. 102's third pair is D_ψ, NOTES 9).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml

from mavshared.expr import evaluate
from sim.disturbances import ENTRY_TYPES, Entry, entry_type, parse_disturbances
from sim.errors import SimConfigError
from sim.rotors import headroom, rejection_headroom
from sim.vehicle import load_vehicle

P = load_vehicle()


def sc(axis, start, end, *terms):
    """A sinusoids entry; each term ``(amp, freq, fn)``."""
    return {"type": "sinusoids", "axis": axis, "start": start, "end": end,
            "terms": [{"amp": a, "freq": w, "fn": fn} for a, w, fn in terms]}


def pair(axis, start, end, a_sin, w_sin, a_cos, w_cos):
    return sc(axis, start, end, (a_sin, w_sin, "sin"), (a_cos, w_cos, "cos"))


EQ101 = [
    pair("x", 0, "pi", 1, 4, 1, 4), pair("x", "pi", 80, 1.3, 4, 1.3, 4),
    pair("y", 0, "5/7*pi", 1, 5, 1, 5), pair("y", "5/7*pi", 80, 1.1, 5, 1.4, 5),
    pair("z", 0, "2*pi", 1, 5, 1, 5), pair("z", "2*pi", 80, 2, 4, 2, 5),
]
EQ102 = [
    pair("phi", 0, "2*pi", 1.3, 5, 1.3, 5), pair("phi", "2*pi", "8*pi", 4, 5, 4, 5),
    pair("theta", 0, "2*pi", 1.6, 5, 1.6, 5), pair("theta", "2*pi", "8*pi", 4, 5, 4, 5),
    pair("psi", 0, "2*pi", 1.5, 5, 2, 5), pair("psi", "2*pi", "8*pi", 5, 4, 5, 5),
]
EQ103 = [
    pair("x", 0, "pi", 1, 4, 1, 4), pair("x", "pi", "8*pi", 1, 40, 1, 40),
    pair("y", 0, "5/7*pi", 1, 5, 1, 5), pair("y", "5/7*pi", "8*pi", 1, 50, 1, 50),
    pair("z", 0, "2*pi", 1, 5, 1, 5), pair("z", "2*pi", "8*pi", 1, 100, 1, 100),
]
EQ104 = [
    pair("phi", 0, "2*pi", 3, 5, 3, 5), pair("phi", "2*pi", "8*pi", 1, 100, 1, 100),
    pair("theta", 0, "2*pi", 1.6, 5, 1.6, 5), pair("theta", "2*pi", "8*pi", 1.6, 5, 1.6, 5),
    pair("psi", 0, "2*pi", 5, 100, 2, 100), pair("psi", "2*pi", "8*pi", 1, 100, 1, 100),
]
s, c = math.sin, math.cos


def test_eq101_reproduces_the_paper_at_sample_times():
    ds = parse_disturbances(EQ101, "eq101")
    cases = {
        1.0: (s(4) + c(4), s(5) + c(5), s(5) + c(5)),
        2.0: (s(8) + c(8), s(10) + c(10), s(10) + c(10)),
        2.3: (s(9.2) + c(9.2), 1.1 * s(11.5) + 1.4 * c(11.5), s(11.5) + c(11.5)),
        7.0: (1.3 * (s(28) + c(28)), 1.1 * s(35) + 1.4 * c(35), 2 * s(28) + 2 * c(35)),
        79.9: (1.3 * (s(319.6) + c(319.6)), 1.1 * s(399.5) + 1.4 * c(399.5),
               2 * s(319.6) + 2 * c(399.5)),
    }
    for t, (dx, dy, dz) in cases.items():
        assert ds.value(t) == pytest.approx((dx, dy, dz, 0, 0, 0), abs=1e-12), t
    assert ds.value(80.0) == (0.0,) * 6  # window [start, end)
    assert ds.value(-0.1) == (0.0,) * 6
    # Switching instants: the later window owns the boundary (paper: ]π, 80], measure zero).
    assert ds.value(math.pi)[0] == pytest.approx(1.3 * (s(4 * math.pi) + c(4 * math.pi)))
    assert ds.value(math.pi - 1e-9)[0] == pytest.approx(1.0, abs=1e-7)


def test_eq102_and_104_attitude_values():
    d2 = parse_disturbances(EQ102, "eq102")
    t = 10.0
    assert d2.value(t)[3:] == pytest.approx((4 * (s(50) + c(50)), 4 * (s(50) + c(50)),
                                             5 * s(40) + 5 * c(50)), abs=1e-12)
    assert d2.value(8 * math.pi) == (0.0,) * 6
    d4 = parse_disturbances(EQ104, "eq104")
    assert d4.value(1.0)[5] == pytest.approx(5 * s(100) + 2 * c(100), abs=1e-12)


def test_yaml_text_with_pi_expressions():
    text = """
disturbances:
  - {type: sinusoids, axis: x, start: 0, end: pi,
     terms: [{amp: 1.0, freq: 4, fn: sin}, {amp: 1.0, freq: 4, fn: cos}]}
  - {type: sinusoids, axis: psi, start: "5/7*pi", end: "8*pi",
     terms: [{amp: 2, freq: 3, phase: "pi/2"}]}
"""
    ds = parse_disturbances(yaml.safe_load(text)["disturbances"], "scn.yaml")
    assert ds.value(1.0)[0] == pytest.approx(s(4) + c(4), abs=1e-12)
    assert ds.value(3.0)[5] == pytest.approx(2 * c(9), abs=1e-12)
    assert ds.value(2.0)[5] == 0.0  # 2 < 5π/7


def test_step_ramp_hold_and_sum():
    ds = parse_disturbances([
        {"type": "step", "axis": "z", "start": 1, "end": 2, "value": -3.0},
        {"type": "step", "axis": "z", "start": 1.5, "value": 1.0},
        {"type": "ramp", "axis": "theta", "start": 2, "end": 4, "to": 2.0},
        {"type": "ramp", "axis": "phi", "start": 2, "end": 4, "from": 1.0, "to": -1.0,
         "hold": True},
    ], "src")
    assert ds.value(0.5) == (0.0,) * 6
    assert ds.value(1.2)[2] == -3.0 and ds.value(1.7)[2] == -2.0 and ds.value(9.0)[2] == 1.0
    assert ds.value(3.0)[4] == pytest.approx(1.0) and ds.value(3.0)[3] == pytest.approx(0.0)
    assert ds.value(4.0)[4] == 0.0 and ds.value(100.0)[3] == -1.0


def test_force_and_torque_kinds_scale_by_mass_and_inertia():
    ds = parse_disturbances([
        {"type": "step", "axis": "x", "kind": "force", "value": P.mass * 2.0},
        {"type": "step", "axis": "psi", "kind": "torque", "value": P.Jzz * 3.0},
        {"type": "step", "axis": "theta", "kind": "torque", "value": P.Jyy},
    ], "src", P)
    assert ds.value(0.0) == pytest.approx((2.0, 0, 0, 0, 1.0, 3.0), rel=1e-14)
    with pytest.raises(SimConfigError, match=r"src: disturbances\[0\]\.kind: 'force' applies"):
        parse_disturbances([{"type": "step", "axis": "phi", "kind": "force", "value": 1}],
                           "src", P)


def test_sample_matches_value():
    ds = parse_disturbances(EQ103 + EQ104 + [
        {"type": "ramp", "axis": "x", "start": 1, "end": 3, "to": 2.0, "hold": True}], "s")
    t = np.linspace(-1.0, 30.0, 3001)
    assert ds.sample(t) == pytest.approx(np.array([ds.value(v) for v in t]), abs=1e-12)


def test_registry_takes_new_types():
    @entry_type
    class Square(Entry):
        type_name = "test_square"
        keys = ("amp",)

        def __init__(self, window, amp):
            super().__init__(window)
            self.amp = amp

        @classmethod
        def parse(cls, fields, window):
            return cls(window, fields.number("amp"))

        def shape(self, t):
            return self.amp if math.sin(t) >= 0 else -self.amp

    try:
        ds = parse_disturbances([{"type": "test_square", "axis": "y", "amp": 2}], "s")
        assert ds.value(1.0)[1] == 2.0 and ds.value(4.0)[1] == -2.0
    finally:
        del ENTRY_TYPES["test_square"]


def test_safe_evaluator():
    assert evaluate("5/7*pi") == pytest.approx(5 / 7 * math.pi)
    assert evaluate("-(2 + 1) * pi / 2") == pytest.approx(-1.5 * math.pi)
    assert evaluate("8*pi") == pytest.approx(8 * math.pi) and evaluate("inf") == math.inf
    for bad in ("__import__('os')", "pi.real", "e", "1/0", "[1]", "2**2000.0", "lambda: 1",
                "x" * 200):
        with pytest.raises(ValueError):
            evaluate(bad)


OK = {"type": "step", "axis": "x", "start": 0, "end": 1, "value": 1.0}


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({**OK, "start": 5, "end": 3},
         "src.yaml: disturbances[3].end: must be greater than start (got end=3, start=5)"),
        ({**OK, "type": "gust"}, "src.yaml: disturbances[3].type: must be one of dryden, impulse,"),
        ({**OK, "type": ["step"]}, "src.yaml: disturbances[3].type: must be one of"),
        ({**OK, "valu": 1}, "src.yaml: disturbances[3].valu: unknown key (expected one of"),
        ({**OK, "value": "big"}, "src.yaml: disturbances[3].value: must be a number or an "
                                  "expression of pi"),
        ({**OK, "value": True}, "src.yaml: disturbances[3].value: must be a number (got True)"),
        ({k: v for k, v in OK.items() if k != "value"}, "disturbances[3].value: missing"),
        ({**OK, "axis": "w"}, "src.yaml: disturbances[3].axis: must be one of x, y, z, phi"),
        ({**OK, "kind": "jerk"}, "disturbances[3].kind: must be one of acceleration, force"),
        ({**OK, "start": "2*e"}, "disturbances[3].start: must be a number or an expression"),
        ({**OK, "start": "inf"}, "disturbances[3].start: must be a finite number"),
        ({**OK, "label": 3}, "disturbances[3].label: must be a string"),
        ({"type": "ramp", "axis": "x", "to": 1}, "disturbances[3].end: must be finite for a ramp"),
        ({"type": "ramp", "axis": "x", "end": 2, "to": 1, "hold": "yes"},
         "disturbances[3].hold: must be true or false"),
        ({"type": "sinusoids", "axis": "x", "terms": []}, "disturbances[3].terms: must be a "
                                                          "non-empty list"),
        ({"type": "sinusoids", "axis": "x", "terms": [{"amp": 1, "freq": 2, "fn": "tan"}]},
         "disturbances[3].terms[0].fn: must be one of sin, cos (got 'tan')"),
        ({"type": "sinusoids", "axis": "x", "terms": [{"amp": 1, "frq": 2}]},
         "disturbances[3].terms[0].frq: unknown key"),
        ({"type": "sinusoids", "axis": "x", "terms": [{"amp": 1}]},
         "disturbances[3].terms[0].freq: missing"),
        ({"type": "sinusoids", "axis": "x", "terms": [5]}, "disturbances[3].terms[0]: expected"),
        ("step", "src.yaml: disturbances[3]: expected a mapping with a 'type'"),
    ],
)
def test_bad_entries_name_source_and_key_path(entry, message):
    with pytest.raises(SimConfigError) as err:
        parse_disturbances([OK, OK, OK, entry], "src.yaml")
    assert message in str(err.value) and "\n" not in str(err.value)


def test_not_a_list_and_empty():
    with pytest.raises(SimConfigError, match=r"^src: disturbances: must be a list"):
        parse_disturbances({"type": "step"}, "src")
    assert len(parse_disturbances(None, "src")) == 0
    assert parse_disturbances([], "src").value(1.0) == (0.0,) * 6


# --- margins of the vehicle against the paper's disturbances -------------------------------

def _min_headroom(entries, t_end):
    t = np.arange(0.0, t_end, 1e-3)
    return float(rejection_headroom(P, parse_disturbances(entries, "paper").sample(t)).min())


def test_paper_scenarios_are_rejectable_at_rest():
    """Holding still against eqs. (101)-(104) needs rotor speeds inside the limits."""
    nominal = float(rejection_headroom(P, np.zeros((1, 6)))[0])
    scen2 = _min_headroom(EQ101 + EQ102, 8 * math.pi)
    scen3 = _min_headroom(EQ103 + EQ104, 8 * math.pi)
    print(f"\nheadroom (fraction of ω_max²): hover {nominal:.3f}, scenario 2 {scen2:.3f}, "
          f"scenario 3 {scen3:.3f}")
    assert scen2 > 0.0 and scen3 > 0.0
    # With the source model's d = 3.2320e-7 scenario 2's yaw peak cannot be held (d/b too small).
    small_d = dataclasses.replace(P, d=3.2320e-7)
    d2 = parse_disturbances(EQ101 + EQ102, "paper").sample(np.arange(0.0, 8 * math.pi, 1e-3))
    assert float(rejection_headroom(small_d, d2).min()) < 0.0


def test_yaw_torque_at_hover_thrust_is_capped_by_d_over_b():
    """At T = m g the yaw torque is at most d·m·g/b, whatever ω_max."""
    cap = P.d * P.mass * P.g / P.b
    for p in (P, dataclasses.replace(P, omega_max=2 * P.omega_max)):
        room = headroom(p, np.full(2, P.mass * P.g), np.array([[0, 0, 0.99 * cap],
                                                               [0, 0, 1.01 * cap]]))
        assert room[0] > 0.0 > room[1]
    peak = max(abs(v) for v in parse_disturbances(EQ102, "p").sample(
        np.arange(2 * math.pi, 8 * math.pi, 1e-4))[:, 5])
    assert 9.5 < peak <= 10.0  # 5 sin 4t + 5 cos 5t
    assert cap / P.Jzz > peak


# --- impulse and noise ------------------------------------------------------------------------

def test_impulse_by_area_and_by_peak():
    ds = parse_disturbances([
        {"type": "impulse", "axis": "y", "start": 1.0, "width": 0.01, "area": 0.05},
        {"type": "impulse", "axis": "phi", "kind": "torque", "start": 2.0, "width": 0.002,
         "peak": P.Jxx * 40.0},
    ], "src", P)
    assert ds.value(0.999) == (0.0,) * 6 and ds.value(1.01) == (0.0,) * 6
    assert ds.value(1.0)[1] == pytest.approx(5.0) and ds.value(1.0099)[1] == pytest.approx(5.0)
    assert ds.value(2.001)[3] == pytest.approx(40.0) and ds.value(2.002)[3] == 0.0
    # Held over 1 ms physics steps, the velocity change is the area (aligned start and width).
    t = np.arange(0.0, 3.0, 1e-3)
    assert ds.sample(t)[:, 1].sum() * 1e-3 == pytest.approx(0.05, rel=1e-9)


def test_noise_is_band_limited_seeded_and_stationary():
    """First-order Gauss-Markov: σ, and correlation e^{−Δt/τ} with τ = 1/(2π f_c)."""
    entry = {"type": "noise", "axis": "z", "sigma": 0.8, "bandwidth": 2.0, "start": 1.0,
             "end": 401.0}
    a = parse_disturbances([entry], "s", seed=5)
    t = np.arange(0.0, 402.0, 2e-3)
    z = a.sample(t)[:, 2]
    assert np.all(z[t < 1.0] == 0.0) and np.all(z[t >= 401.0] == 0.0)
    y = z[(t >= 1.0) & (t < 401.0)]
    tau = 1.0 / (2 * math.pi * 2.0)
    lag = round(tau / 2e-3)
    r = float(np.mean((y[:-lag] - y.mean()) * (y[lag:] - y.mean())) / np.var(y))
    print(f"\nnoise: std {y.std():.3f} (σ 0.8), R(τ) {r:.3f} (e^-1 = {math.exp(-1):.3f})")
    assert y.std() == pytest.approx(0.8, rel=0.05)
    assert r == pytest.approx(math.exp(-1.0), abs=0.05)  # T/τ ≈ 5000: s.e. ≈ 0.02
    assert np.array_equal(parse_disturbances([entry], "s", seed=5).sample(t)[:, 2], z)
    assert not np.array_equal(parse_disturbances([entry], "s", seed=6).sample(t)[:, 2], z)
    # Two noise entries in one list draw from their own streams.
    two = parse_disturbances([entry, {**entry, "axis": "x"}], "s", seed=5).sample(t[:5000])
    assert np.array_equal(two[:, 2], z[:5000]) and not np.array_equal(two[:, 0], two[:, 2])


@pytest.mark.parametrize(("entry", "message"), [
    ({"type": "impulse", "axis": "x", "width": 0.01}, "disturbances[0].area: give exactly one"),
    ({"type": "impulse", "axis": "x", "width": 0.01, "area": 1, "peak": 2},
     "disturbances[0].area: give exactly one"),
    ({"type": "impulse", "axis": "x", "width": 0, "area": 1}, "width: must be > 0 s"),
    ({"type": "impulse", "axis": "x", "width": 0.1, "area": 1, "end": 3},
     "end: is start + width for an impulse"),
    ({"type": "noise", "axis": "x", "sigma": -1, "bandwidth": 2}, "sigma: must be >= 0"),
    ({"type": "noise", "axis": "x", "sigma": 1, "bandwidth": 0}, "bandwidth: must be in (0, 1000]"),
    ({"type": "noise", "axis": "x", "sigma": 1}, "bandwidth: missing"),
])
def test_bad_impulse_and_noise_entries(entry, message):
    with pytest.raises(SimConfigError) as err:
        parse_disturbances([entry], "src.yaml")
    assert message in str(err.value) and "\n" not in str(err.value)


def test_docs_examples_load(tmp_path):
    """Every YAML example of the world-side sections of docs/scenarios.md loads in the sim."""
    import re
    from pathlib import Path

    from sim.world import load_world

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text()
    world_part = doc[doc.index("## Disturbance entries"):doc.index("## Criteria")]
    blocks = re.findall(r"```yaml\n(.*?)```", world_part, re.S)
    assert len(blocks) >= 10
    kinds = set()
    for i, block in enumerate(blocks):
        path = tmp_path / f"ex{i}.yaml"
        path.write_text(block)
        w = load_world(path)
        kinds.update(type(e).__name__ for e in w.disturbances.entries)
        kinds.update(type(e).__name__ for e in (w.disturbances.wind.entries
                                                if w.disturbances.wind else ()))
        kinds.update(f"event:{c.motor is not None}" for c in (w.disturbances.events.changes
                                                              if w.disturbances.events else ()))
        kinds.update(f"fault:{f.kind}" for f in w.sensor_faults)
        kinds.update(f"link:{f.kind}" for f in w.link_faults + w.gcs_link_faults)
    for name in ("Sinusoids", "Step", "Ramp", "Impulse", "Noise", "Constant", "Gust", "Dryden",
                 "event:True", "event:False", "fault:gps_loss", "fault:baro_drift",
                 "link:latency", "link:burst", "link:duplicate", "link:reorder"):
        assert name in kinds, name
