"""The paper's quadrotor model (sim/model.py, sim/rotors.py, sim/vehicle.py).

Signs are derived from the layout geometry, not hard-coded per motor; the RK4
integrator is checked against a tight ``solve_ivp`` reference that is written
independently here (16 states, rotor lag as an ODE, torques as r × F).
"""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from mavshared.frames import euler_rates_to_body_rates, euler_to_matrix
from sim.disturbances import parse_disturbances
from sim.errors import SimConfigError
from sim.model import Quadrotor
from sim.rotors import (
    allocate,
    allocation_matrix,
    command_to_omega,
    hover_command,
    hover_speeds,
    omega_to_command,
)
from sim.vehicle import DEFAULT_VEHICLE, load_vehicle

P = load_vehicle()
ZERO6 = (0.0,) * 6


def hover_cmd() -> list[float]:
    return [hover_command(P)] * len(P.rotors)


# --- vehicle file --------------------------------------------------------------------

def test_vehicle_file_values_and_margins():
    assert P.mass == 0.486 and P.g == 9.8 and P.Jzz == 7.6566e-3 and P.Irr == 2.8385e-5
    assert P.drag_rot_form == "abs"
    assert P.thrust_to_weight == pytest.approx(3.0, abs=0.01)
    assert P.hover_omega == pytest.approx(math.sqrt(0.486 * 9.8 / (4 * 2.9842e-5)))


def test_flight_controller_reads_the_same_numbers():
    from fomav.control.airframe import load_airframe  # orchestration-level cross-check

    a = load_airframe(DEFAULT_VEHICLE)
    assert (a.mass, a.g, a.Jxx, a.Jyy, a.Jzz, a.Irr) == (P.mass, P.g, P.Jxx, P.Jyy, P.Jzz, P.Irr)
    assert (a.b, a.d, a.omega_min, a.omega_max) == (P.b, P.d, P.omega_min, P.omega_max)
    assert a.motor_time_constant == P.time_constant
    assert [(r.x, r.y, r.spin) for r in a.rotors] == [(r.x, r.y, r.spin) for r in P.rotors]


def _write(tmp_path, tree):
    path = tmp_path / "v.yaml"
    path.write_text(yaml.safe_dump(tree) if not isinstance(tree, str) else tree)
    return path


def _base():
    return yaml.safe_load(DEFAULT_VEHICLE.read_text())


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda t: t.update(mass=-1.0), "mass: must be > 0"),
        (lambda t: t.update(mass="heavy"), "mass: must be a finite number"),
        (lambda t: t.update(masss=1.0), "masss: unknown key"),
        (lambda t: t["inertia"].pop("Jyy"), "inertia.Jyy: missing"),
        (lambda t: t["drag"].update(rotational_form="cubic"), "drag.rotational_form"),
        (lambda t: t["rotors"].update(omega_min=400.0), "rotors.omega_min: must be less"),
        (lambda t: t["rotors"]["layout"][2].update(spin=2), "rotors.layout[2].spin"),
        (lambda t: t["rotors"]["layout"][1].update(z=0.1), "rotors.layout[1].z: unknown key"),
        (lambda t: t["rotors"].update(layout=[]), "rotors.layout: must list"),
        (lambda t: t["rotors"].update(layout=t["rotors"]["layout"] * 5),
         "rotors.layout: at most 16 rotors"),
        (lambda t: t["rotors"].update(time_constant=-0.01), "rotors.time_constant: must be >="),
        (lambda t: t.update(drag=5), "drag: expected a mapping"),
    ],
)
def test_bad_vehicle_file_names_file_and_key(tmp_path, edit, needle):
    tree = _base()
    edit(tree)
    path = _write(tmp_path, tree)
    with pytest.raises(SimConfigError) as err:
        load_vehicle(path)
    msg = str(err.value)
    assert msg.startswith(str(path)) and needle in msg and "\n" not in msg


def test_missing_and_unparsable_vehicle_file(tmp_path):
    with pytest.raises(SimConfigError, match="vehicle file not found"):
        load_vehicle(tmp_path / "nope.yaml")
    with pytest.raises(SimConfigError, match="not valid YAML"):
        load_vehicle(_write(tmp_path, "mass: [1, 2\n"))
    with pytest.raises(SimConfigError, match="expected a mapping"):
        load_vehicle(_write(tmp_path, "- 1\n- 2\n"))


# --- rotors --------------------------------------------------------------------------

def test_command_mapping_is_linear_in_rotor_speed_and_inverts():
    assert command_to_omega(0.0, P) == P.omega_min and command_to_omega(1.0, P) == P.omega_max
    assert command_to_omega(0.5, P) == pytest.approx(0.5 * (P.omega_min + P.omega_max))
    assert command_to_omega(7.0, P) == P.omega_max and command_to_omega(-3.0, P) == P.omega_min
    assert command_to_omega(float("nan"), P) == P.omega_min
    for w in (P.omega_min, 123.4, P.hover_omega, P.omega_max):
        assert command_to_omega(omega_to_command(w, P), P) == pytest.approx(w, rel=1e-14)


def test_allocation_inverts_mixing_and_hover_is_equal_speeds():
    m = allocation_matrix(P)
    wrench = (5.0, 0.01, -0.02, 0.03)
    w2 = allocate(P, wrench[0], wrench[1:])
    assert m @ np.array(w2) == pytest.approx(wrench, rel=1e-12)
    assert hover_speeds(P) == [P.hover_omega] * 4


def test_each_rotor_pushes_the_axes_its_geometry_says():
    """A faster rotor i: z̈ > 0, sign φ̈ = sign y_i, sign θ̈ = −sign x_i, sign ψ̈ = −spin_i."""
    for i, r in enumerate(P.rotors):
        speeds = hover_speeds(P)
        speeds[i] += 20.0
        q = Quadrotor(P, rotor_speeds=speeds)
        ddphi, ddtheta, ddpsi = q.euler_acc()
        assert q.accel()[2] > 0.0
        for acc, lever in ((ddphi, r.y), (ddtheta, -r.x), (ddpsi, -r.spin)):
            assert (acc > 1e-6) if lever > 0 else (acc < -1e-6) if lever < 0 else abs(acc) < 1e-12


def test_paper_quad_named_signs():
    """The '+' layout: left rotor rolls φ positive, front pitches θ negative (FLU, NWU)."""
    left = max(range(4), key=lambda i: P.rotors[i].y)
    front = max(range(4), key=lambda i: P.rotors[i].x)
    for i, axis, sign in ((left, 0, 1.0), (front, 1, -1.0)):
        speeds = hover_speeds(P)
        speeds[i] += 10.0
        assert sign * Quadrotor(P, rotor_speeds=speeds).euler_acc()[axis] > 0.0
    # Positive θ tilts thrust toward +x (north), positive φ toward −y (east): eq. (49).
    assert Quadrotor(P, euler=(0.0, 0.1, 0.0)).accel()[0] > 0.0
    assert Quadrotor(P, euler=(0.1, 0.0, 0.0)).accel()[1] < 0.0
    # ψ = 90° turns a positive θ's push from +x to +y.
    ax, ay, _ = Quadrotor(P, euler=(0.0, 0.1, math.pi / 2)).accel()
    assert ay > 0.0 and abs(ax) < 1e-12


# --- equilibrium, outputs -------------------------------------------------------------

def test_hover_command_keeps_it_still():
    q = Quadrotor(P, pos=(1.0, -2.0, 3.0), euler=(0.0, 0.0, 0.7))
    u = hover_cmd()
    for _ in range(5000):
        q.step(1e-3, u, ZERO6)
    assert q.t == pytest.approx(5.0)
    assert max(abs(a - b) for a, b in zip(q.state, [1, -2, 3, 0, 0, 0, 0, 0, 0.7, 0, 0, 0],
                                           strict=True)) < 1e-9
    assert q.rotor_speeds == pytest.approx([P.hover_omega] * 4, rel=1e-12)


def test_time_does_not_drift():
    q = Quadrotor(P)
    for _ in range(20000):
        q.step(1e-3, q.motor_cmd, ZERO6)
    assert q.t == 20.0
    q.step(5e-4, q.motor_cmd, ZERO6)
    assert q.t == 20.0005
    q.t = 3.0  # a reset of the clock holds
    q.step(5e-4, q.motor_cmd, ZERO6)
    assert q.t == 3.0005


def test_specific_force_at_hover_and_tilted():
    q = Quadrotor(P)
    assert q.specific_force_body() == pytest.approx((0.0, 0.0, P.g), abs=1e-12)
    # At rest, no drag or disturbance, the accelerometer sees thrust only, along body z.
    q = Quadrotor(P, euler=(0.3, -0.2, 1.1))
    t, _, _ = q.thrust_torques()
    assert q.specific_force_body() == pytest.approx((0.0, 0.0, t / P.mass), abs=1e-12)
    # A disturbance acceleration is a force: the accelerometer sees it, rotated to the body.
    q.step(1e-3, q.motor_cmd, (0.5, 0.0, 0.0, 0.0, 0.0, 0.0))
    r = euler_to_matrix(*q.euler)
    ax, ay, az = q.accel()
    expect = [r[0][k] * ax + r[1][k] * ay + r[2][k] * (az + P.g) for k in range(3)]
    assert q.specific_force_body() == pytest.approx(expect, abs=1e-12)


def test_body_rates_from_euler_rates():
    q = Quadrotor(P, euler=(0.2, -0.4, 1.0), euler_rate=(0.3, -0.1, 0.5))
    assert q.body_rates() == euler_rates_to_body_rates(0.2, -0.4, (0.3, -0.1, 0.5))
    assert Quadrotor(P, euler_rate=(0.3, -0.1, 0.5)).body_rates() == pytest.approx((0.3, -0.1, 0.5))


def test_thrust_torques_from_rotor_speeds():
    w = [210.0, 190.0, 205.0, 180.0]
    t, (tp, tt, ts), om = Quadrotor(P, rotor_speeds=w).thrust_torques()
    f = [P.b * v * v for v in w]
    assert t == pytest.approx(sum(f))
    # '+' layout: front, left, back, right with spins +, -, +, -.
    assert tp == pytest.approx(0.25 * (f[1] - f[3]))
    assert tt == pytest.approx(-0.25 * (f[0] - f[2]))
    assert ts == pytest.approx(-P.d * (w[0] ** 2 - w[1] ** 2 + w[2] ** 2 - w[3] ** 2))
    assert om == pytest.approx(-w[0] + w[1] - w[2] + w[3])


# --- motors ------------------------------------------------------------------------------

def test_motor_lag_step_response_is_first_order():
    q = Quadrotor(P)
    w0 = P.hover_omega
    tau = P.time_constant
    n = round(tau / 1e-3)
    for _ in range(n):
        q.step(1e-3, [1.0] * 4, ZERO6)
    expect = P.omega_max + (w0 - P.omega_max) * math.exp(-n * 1e-3 / tau)
    assert q.rotor_speeds == pytest.approx([expect] * 4, rel=1e-12)
    risen = (q.rotor_speeds[0] - w0) / (P.omega_max - w0)
    assert risen == pytest.approx(1 - math.exp(-1), abs=0.05)  # 63 % after one τ_m


def test_no_lag_follows_the_command_at_once():
    p0 = dataclasses.replace(P, time_constant=0.0)
    q = Quadrotor(p0)
    q.step(1e-3, [1.0, 0.0, 1.0, 0.0], ZERO6)
    assert q.rotor_speeds == [P.omega_max, P.omega_min, P.omega_max, P.omega_min]


def test_rotor_speeds_saturate_and_nan_reads_as_off():
    q = Quadrotor(P)
    for _ in range(300):
        q.step(1e-3, [2.0, -1.0, 1.0, 0.0], ZERO6)
        assert all(P.omega_min <= w <= P.omega_max for w in q.rotor_speeds)
    assert q.rotor_speeds[0] == pytest.approx(P.omega_max, rel=1e-6)
    assert q.rotor_speeds[1] == pytest.approx(P.omega_min, abs=1e-3)
    assert q.rotor_speeds[0] == q.rotor_speeds[2]
    assert q.motor_cmd == [1.0, 0.0, 1.0, 0.0]
    q.step(1e-3, [float("nan"), 0.5, 0.5, 0.5], ZERO6)
    assert q.nan_commands == 1 and q.motor_cmd[0] == 0.0
    assert all(math.isfinite(v) for v in q.state)
    over = Quadrotor(P, rotor_speeds=[1e4, -5.0, 200.0, 200.0])
    assert over.rotor_speeds[:2] == [P.omega_max, P.omega_min]


def test_bad_step_arguments():
    q = Quadrotor(P)
    with pytest.raises(ValueError, match="dt"):
        q.step(2e-3, hover_cmd(), ZERO6)
    with pytest.raises(ValueError, match="dt"):
        q.step(0.0, hover_cmd(), ZERO6)
    with pytest.raises(ValueError, match="motor_cmd takes 4"):
        q.step(1e-3, [0.5] * 3, ZERO6)
    with pytest.raises(ValueError, match="disturbance takes 6"):
        q.step(1e-3, hover_cmd(), (0.0,) * 3)
    with pytest.raises(ValueError, match="rotor_speeds takes 4"):
        Quadrotor(P, rotor_speeds=[1.0])


# --- terms of eq. (49) ------------------------------------------------------------------

def test_gyroscopic_term():
    """φ̈ gets −I_rr/J_xx Ω_r θ̇ and θ̈ gets +I_rr/J_yy Ω_r φ̇ (eq. 49), Ω_r = Σ −spin_i ω_i."""
    w = [190.0, 210.0, 190.0, 210.0]  # Ω_r = 40 rad/s, no roll/pitch torque
    rates = (0.4, -0.7, 0.0)
    with_gyro = Quadrotor(P, euler_rate=rates, rotor_speeds=w)
    no_gyro = Quadrotor(dataclasses.replace(P, Irr=0.0), euler_rate=rates, rotor_speeds=w)
    om = with_gyro.thrust_torques()[2]
    assert om == pytest.approx(40.0)
    d = [a - b for a, b in zip(with_gyro.euler_acc(), no_gyro.euler_acc(), strict=True)]
    assert d[0] == pytest.approx(-P.Irr / P.Jxx * om * rates[1], rel=1e-12)
    assert d[1] == pytest.approx(P.Irr / P.Jyy * om * rates[0], rel=1e-12)
    assert d[2] == 0.0
    assert abs(d[0]) > 1e-3


@pytest.mark.parametrize("rate", [2.0, -2.0])
def test_rotational_drag_forms(rate):
    """``abs`` always opposes the rate; ``square`` (as printed) pushes negative rates further."""
    accs = {}
    for form in ("abs", "square"):
        p = dataclasses.replace(P, drag_rot_form=form, Irr=0.0)
        accs[form] = Quadrotor(p, euler_rate=(rate, rate, rate)).euler_acc()
    for k, (j, kd) in enumerate(zip((P.Jxx, P.Jyy, P.Jzz), P.drag_rot, strict=True)):
        coriolis = [(P.Jyy - P.Jzz) / P.Jxx, (P.Jzz - P.Jxx) / P.Jyy, (P.Jxx - P.Jyy) / P.Jzz][k]
        drag_abs = accs["abs"][k] - coriolis * rate * rate
        drag_sq = accs["square"][k] - coriolis * rate * rate
        assert drag_abs == pytest.approx(-kd / j * rate * abs(rate), rel=1e-12)
        assert drag_sq == pytest.approx(-kd / j * rate * rate, rel=1e-12)
        assert drag_abs * rate < 0.0  # dissipative
        assert (drag_sq * rate < 0.0) == (rate > 0.0)


def test_translational_drag_is_linear():
    for v in (1.0, -3.0):
        q = Quadrotor(P, vel=(v, 2 * v, 0.5 * v))
        ax, ay, az = q.accel()
        assert (ax, ay) == pytest.approx((-P.drag_xyz[0] / P.mass * v,
                                          -P.drag_xyz[1] / P.mass * 2 * v), rel=1e-12)
        assert az == pytest.approx(-P.drag_xyz[2] / P.mass * 0.5 * v, abs=1e-12)


def test_disturbances_enter_as_accelerations():
    q = Quadrotor(P)
    d = (0.1, -0.2, 0.3, 1.0, -2.0, 3.0)
    q.step(1e-3, hover_cmd(), d)
    ref = Quadrotor(P)
    ref.step(1e-3, hover_cmd(), ZERO6)
    ref.disturbance = d
    assert q.accel() == pytest.approx(ref.accel()[:3], abs=1e-3)
    assert [a - b for a, b in zip(q.euler_acc(), Quadrotor(P).euler_acc(), strict=True)] \
        == pytest.approx(d[3:], rel=1e-3)
    # After 1 ms held constant: Δv = D h, Δp = D h²/2 (plus tiny drag and coupling terms).
    assert q.vel == pytest.approx((0.1e-3, -0.2e-3, 0.3e-3), rel=1e-4)
    assert q.euler == pytest.approx((0.5e-6, -1e-6, 1.5e-6), rel=1e-3)


# --- integrator accuracy -------------------------------------------------------------------

def _reference_rhs(t, s, wc, d, p):
    """Eq. (49) + lag, 16 states, written apart from sim/model.py (r × F, R from frames)."""
    vx, vy, vz, phi, th, psi, dphi, dth, dpsi = s[3:12]
    w = s[12:16]
    f = p.b * w * w
    torque = np.zeros(3)
    for i, r in enumerate(p.rotors):
        torque += np.cross([r.x, r.y, 0.0], [0.0, 0.0, f[i]])
        torque[2] += -r.spin * p.d * w[i] ** 2
    om = sum(-r.spin * w[i] for i, r in enumerate(p.rotors))
    thrust = f.sum()
    rz = np.array(euler_to_matrix(phi, th, psi))[:, 2]  # thrust direction, third column of R
    acc = rz * thrust / p.mass - np.array(p.drag_xyz) / p.mass * np.array([vx, vy, vz])
    acc[2] -= p.g
    jx, jy, jz = p.Jxx, p.Jyy, p.Jzz
    kf, kt, ks = p.drag_rot
    ddphi = dth * dpsi * (jy - jz) / jx - p.Irr / jx * om * dth - kf / jx * dphi * abs(dphi) \
        + torque[0] / jx
    ddth = dphi * dpsi * (jz - jx) / jy + p.Irr / jy * om * dphi - kt / jy * dth * abs(dth) \
        + torque[1] / jy
    ddpsi = dphi * dth * (jx - jy) / jz - ks / jz * dpsi * abs(dpsi) + torque[2] / jz
    dw = (wc - w) / p.time_constant
    return np.concatenate([s[3:6], acc + d[:3], s[9:12], [ddphi + d[3], ddth + d[4],
                                                          ddpsi + d[5]], dw])


def _recorded_inputs(n, h):
    """Motor commands varying every step (random walk plus a 7 Hz swing) and paper-like
    disturbances incl. 100 rad/s terms, sampled at each step start and held."""
    rng = random.Random(7)
    dist = parse_disturbances([
        {"type": "sinusoids", "axis": "x", "terms": [{"amp": 1, "freq": 40}, {"amp": 1,
                                                      "freq": 40, "fn": "cos"}]},
        {"type": "sinusoids", "axis": "z", "terms": [{"amp": 1, "freq": 100}]},
        {"type": "sinusoids", "axis": "phi", "terms": [{"amp": 3, "freq": 5},
                                                        {"amp": 1, "freq": 100, "fn": "cos"}]},
        {"type": "sinusoids", "axis": "psi", "terms": [{"amp": 5, "freq": 100}]},
        {"type": "step", "axis": "theta", "start": 0.5, "value": -1.6},
    ], "test")
    hover = hover_command(P)
    walk = [0.0] * 4
    cmds, ds = [], []
    for k in range(n):
        walk = [min(0.15, max(-0.15, v + rng.gauss(0.0, 0.01))) for v in walk]
        swing = 0.05 * math.sin(2 * math.pi * 7 * k * h)
        cmds.append([hover + walk[i] + (swing if i % 2 else -swing) for i in range(4)])
        ds.append(dist.value(k * h))
    return cmds, ds


# "abs" drag: φ̇|φ̇| has a kink at φ̇ = 0, so a step across a zero rate loses one order
# (observed ratio ~8 when halving h); without rotational drag RK4 shows its order 4 (~16).
CASES = {"abs": (P, 6.0), "no_rot_drag": (dataclasses.replace(P, drag_rot=(0.0, 0.0, 0.0)), 12.0)}


@pytest.fixture(scope="module", params=sorted(CASES))
def reference_run(request):
    p, min_ratio = CASES[request.param]
    h, n = 1e-3, 1500
    cmds, ds = _recorded_inputs(n, h)
    s = np.array([0.0, 0.0, 1.0, 0.2, -0.1, 0.0, 0.05, -0.03, 0.2, 0.5, -0.4, 0.3,
                  *hover_speeds(p)])
    out = [s.copy()]
    for k in range(n):
        wc = np.array([command_to_omega(u, p) for u in cmds[k]])
        sol = solve_ivp(_reference_rhs, (k * h, (k + 1) * h), s, method="DOP853",
                        rtol=1e-12, atol=1e-12, args=(wc, np.array(ds[k]), p))
        s = sol.y[:, -1]
        out.append(s.copy())
    return request.param, p, min_ratio, h, cmds, ds, np.array(out)


def _run_model(p, h, cmds, ds, sub):
    q = Quadrotor(p, pos=(0, 0, 1), vel=(0.2, -0.1, 0), euler=(0.05, -0.03, 0.2),
                  euler_rate=(0.5, -0.4, 0.3))
    out = [q.state + q.rotor_speeds]
    for u, d in zip(cmds, ds, strict=True):
        for _ in range(sub):
            q.step(h / sub, u, d)
        out.append(q.state + q.rotor_speeds)
    return np.array(out)


def test_rk4_matches_solve_ivp(reference_run):
    name, p, min_ratio, h, cmds, ds, ref = reference_run
    err1 = np.abs(_run_model(p, h, cmds, ds, 1) - ref).max(axis=0)
    err2 = np.abs(_run_model(p, h, cmds, ds, 2) - ref).max(axis=0)
    ratio = err1[:12].max() / err2[:12].max()
    print(f"\n[{name}] max |RK4 1 ms - solve_ivp| over 1.5 s: pos {err1[:3].max():.2e} m, "
          f"vel {err1[3:6].max():.2e} m/s, angle {err1[6:9].max():.2e} rad, "
          f"rate {err1[9:12].max():.2e} rad/s, rotor {err1[12:].max():.2e} rad/s; "
          f"error ratio 1 ms / 0.5 ms {ratio:.1f}")
    assert np.abs(ref[-1, 6:12] - ref[0, 6:12]).max() > 0.5  # the run does move
    assert err1[:12].max() < 2e-7
    assert err1[12:].max() < 1e-9  # exact lag solution against the lag ODE
    assert ratio > min_ratio
