"""Metrics on signals whose integrals are known in closed form."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fomav.scenario.metrics import (
    check_criteria,
    compute_metrics,
    iadu,
    iae,
    ise,
    itae,
    settling_time,
    tracking_errors,
    trapezoid,
)
from fomav.scenario.result import RunResult
from fomav.scenario.schema import Criteria

DT = 1e-3
T_END = 2 * math.pi


def make_run(n: int = int(T_END / DT) + 1, **series: np.ndarray) -> RunResult:
    """A RunResult of zeros on ``n`` samples over ``[0, 2π]``; ``series`` replaces any field."""
    t = np.linspace(0.0, T_END, n)
    fields = dict(
        t=t, pos=np.zeros((n, 3)), vel=np.zeros((n, 3)), euler=np.zeros((n, 3)),
        euler_rate=np.zeros((n, 3)), ref_pos=np.zeros((n, 3)), ref_vel=np.zeros((n, 3)),
        ref_yaw=np.zeros(n), att_target=np.zeros((n, 3)), thrust=np.zeros(n),
        torque=np.zeros((n, 3)), motor_cmd=np.zeros((n, 4)), disturbance=np.zeros((n, 6)),
    )
    internals = series.pop("internals", {})
    fields.update(series)
    return RunResult(**fields, internals=internals)


def test_integrals_of_known_signals():
    t = np.linspace(0.0, T_END, 6284)
    e = np.sin(t)
    # ∫0^2π sin² = π, ∫|sin| = 4, ∫ t|sin t| = 4π (π on [0,π] plus 3π on [π,2π]).
    assert ise(t, e) == pytest.approx(math.pi, rel=1e-6)
    assert iae(t, e) == pytest.approx(4.0, rel=1e-5)
    assert itae(t, e) == pytest.approx(4 * math.pi, rel=1e-5)
    assert ise(t, 0.5 * np.ones_like(t)) == pytest.approx(0.25 * T_END, rel=1e-12)
    assert trapezoid(t, t) == pytest.approx(T_END**2 / 2, rel=1e-12)


def test_iadu_sums_absolute_steps():
    assert iadu(np.array([0.0, 1.0, -1.0, -1.0, 2.0])) == pytest.approx(1 + 2 + 0 + 3)
    # Over a 2-D input the columns add up: total variation of sin over [0, 2π] is 4.
    t = np.linspace(0.0, T_END, 10001)
    u = np.column_stack([np.sin(t), 2 * np.sin(t), np.zeros_like(t)])
    assert iadu(u) == pytest.approx(12.0, rel=1e-6)
    assert iadu(np.array([3.0])) == 0.0


def test_settling_time_definition():
    t = np.arange(10) * 0.1
    err = np.array([1, 0.5, 0.2, 0.04, 0.06, 0.03, 0.02, 0.01, 0.0, 0.0])
    assert settling_time(t, err, band=0.05) == pytest.approx(0.5)  # after the 0.06 at t=0.4
    assert settling_time(t, np.zeros(10), band=0.05) == 0.0
    err[-1] = 0.1
    assert settling_time(t, err, band=0.05) is None  # outside at the end: never settled
    err[-1] = np.nan
    assert settling_time(t, err, band=0.05) is None


def test_run_metrics_per_axis_and_attitude_definitions():
    n = int(T_END / DT) + 1
    t = np.linspace(0.0, T_END, n)
    pos = np.zeros((n, 3))
    pos[:, 0] = np.sin(t)            # e_x = sin t
    ref_pos = np.zeros((n, 3))
    ref_pos[:, 2] = -0.5             # e_z = 0.5
    euler = np.zeros((n, 3))
    euler[:, 0] = 0.1                # φ = 0.1 against φ_d = 0.1: no error
    euler[:, 1] = 0.3                # θ = 0.3 against θ_d = 0.1
    euler[:, 2] = math.pi - 0.05     # ψ wraps: against ψ_d = -π + 0.05 the error is -0.1
    att = np.zeros((n, 3))
    att[:, :2] = 0.1
    ref_yaw = np.full(n, -math.pi + 0.05)
    thrust = np.cos(t)
    torque = np.column_stack([np.sin(t), np.zeros(n), np.zeros(n)])
    sigma = np.where(t < 1.0, 100.0, 0.5 * np.sin(t))
    r = make_run(n, pos=pos, ref_pos=ref_pos, euler=euler, att_target=att, ref_yaw=ref_yaw,
                 thrust=thrust, torque=torque, internals={"sigma_x": sigma, "e_x": pos[:, 0]})
    e = tracking_errors(r)
    assert np.allclose(e[:, 5], -0.1)
    m = compute_metrics(r)
    assert m.ise["x"] == pytest.approx(math.pi, rel=1e-6)
    assert m.ise["y"] == 0.0
    assert m.ise["z"] == pytest.approx(0.25 * t[-1], rel=1e-9)
    assert m.ise["phi"] == pytest.approx(0.0, abs=1e-20)
    assert m.ise["theta"] == pytest.approx(0.04 * t[-1], rel=1e-9)
    assert m.ise["psi"] == pytest.approx(0.01 * t[-1], rel=1e-6)
    assert m.iae["x"] == pytest.approx(4.0, rel=1e-5)
    assert m.itae["x"] == pytest.approx(4 * math.pi, rel=1e-5)
    assert m.iadu_thrust == pytest.approx(4.0, rel=1e-5)  # total variation of cos on [0, 2π]
    assert m.iadu_torque == pytest.approx(4.0, rel=1e-5)
    assert m.position_max == pytest.approx(math.sqrt(1 + 0.25), rel=1e-6)
    # RMS of |(sin t, 0, 0.5)| over a full period: sqrt(1/2 + 1/4).
    assert m.position_rms == pytest.approx(math.sqrt(0.75), rel=1e-3)
    assert m.attitude_max_after_1s == pytest.approx(0.2)
    assert m.sigma_max_after_1s == pytest.approx(0.5, rel=1e-6)  # the 100 before 1 s is skipped
    assert m.settling_time is None
    assert not m.diverged


def test_no_sigma_gives_none_and_json_is_valid():
    m = compute_metrics(make_run())
    assert m.sigma_max_after_1s is None
    d = m.to_dict()
    json.dumps(d, allow_nan=False)
    assert set(d["ise"]) == {"x", "y", "z", "phi", "theta", "psi"}


def test_criteria_pass_fail_and_divergence():
    n = 1001
    pos = np.zeros((n, 3))
    pos[:, 1] = 0.2
    r = make_run(n, pos=pos)
    m = compute_metrics(r)
    crit = Criteria(limits={"max_position_error": 0.1, "max_position_rms": 0.5,
                            "max_sigma": 1.0},
                    per_axis={"ise": {"y": 1.0}})
    res = {c.name: c.passed for c in check_criteria(m, crit)}
    assert res == {"no_divergence": True, "max_position_error": False,
                   "max_position_rms": True, "max_sigma": False,  # no σ: cannot pass
                   "ise.y": True}
    r.diverged_at = 0.5
    assert not check_criteria(compute_metrics(r), Criteria())[0].passed
