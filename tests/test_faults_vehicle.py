"""Vehicle changes (sim/events.py): payload drop, mass change, motor degradation and failure.

The physics is checked against eq. (49) and the rotor geometry written out here;
the in-process loop and a real simulator process both fly the same entries.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sim_process import Controller, SimProcess, controller, start_sim  # noqa: F401

from fomav.scenario.inprocess import run_in_process
from fomav.scenario.schema import load_scenario
from sim.disturbances import parse_disturbances
from sim.errors import SimConfigError
from sim.model import Quadrotor
from sim.rotors import hover_command
from sim.vehicle import load_vehicle

P = load_vehicle()
HOVER = [hover_command(P)] * 4
W0 = P.hover_omega


def _world(entries):
    return parse_disturbances(entries, "v.yaml", P)


def _step(quad, ds, t, motors=HOVER):
    quad.step(1e-3, motors, ds.apply(quad, t))


def test_payload_drop_moves_the_hover_equilibrium():
    """Same rotor speeds, lighter vehicle: z̈ = T/m' − g = g (m/m' − 1); then m' hovers."""
    dm = 0.1
    ds = _world([{"type": "payload_drop", "start": 0.5, "mass": dm,
                  "inertia": [1e-4, 1e-4, 2e-4]}])
    quad = Quadrotor(P, pos=(0, 0, 3))
    _step(quad, ds, 0.499)
    assert quad.accel() == pytest.approx((0, 0, 0), abs=1e-9)
    _step(quad, ds, 0.5)
    m1 = P.mass - dm
    assert quad.params.mass == pytest.approx(m1)
    assert (quad.params.Jxx, quad.params.Jzz) == pytest.approx((P.Jxx - 1e-4, P.Jzz - 2e-4))
    assert quad.accel()[2] == pytest.approx(P.g * (P.mass / m1 - 1.0), rel=1e-3)
    # The lighter vehicle's own hover command holds it still.
    light = Quadrotor(quad.params, pos=(0, 0, 3))
    light.step(1e-3, [hover_command(quad.params)] * 4, (0.0,) * 6)
    assert light.accel() == pytest.approx((0, 0, 0), abs=1e-9)
    assert quad.nominal is P  # the vehicle file's values are kept


def test_mass_change_with_end_is_undone():
    ds = _world([{"type": "mass_change", "start": 1.0, "end": 2.0, "delta_mass": 0.2}])
    quad = Quadrotor(P, pos=(0, 0, 3))
    _step(quad, ds, 0.0)
    _step(quad, ds, 1.0)
    assert quad.params.mass == pytest.approx(P.mass + 0.2)
    assert quad.accel()[2] == pytest.approx(P.g * (P.mass / (P.mass + 0.2) - 1.0), rel=1e-3)
    _step(quad, ds, 2.0)
    assert quad.params == P


def test_inertia_change_scales_the_torque_response():
    """Doubling J_xx halves φ̈ for the same rotor torque (τ_φ/J_xx in eq. 49)."""
    speeds = [W0, W0 * 1.01, W0, W0 * 0.99]  # left rotor up, right rotor down: τ_φ > 0
    plain = Quadrotor(P, pos=(0, 0, 3), rotor_speeds=speeds)
    heavy = Quadrotor(P, pos=(0, 0, 3), rotor_speeds=speeds)
    _world([{"type": "mass_change", "delta_mass": 0.0,
             "delta_inertia": [P.Jxx, 0, 0]}]).apply(heavy, 0.0)
    assert plain.euler_acc()[0] > 1.0
    assert heavy.euler_acc()[0] == pytest.approx(plain.euler_acc()[0] / 2.0, rel=1e-9)


def _expected_euler_acc(eff, speeds):
    """(φ̈, θ̈, ψ̈) at rest from the layout: τ = Σ e_i (b y_i, −b x_i, −spin_i d) ω_i²."""
    tp = sum(e * P.b * r.y * w * w for e, r, w in zip(eff, P.rotors, speeds, strict=True))
    tt = sum(-e * P.b * r.x * w * w for e, r, w in zip(eff, P.rotors, speeds, strict=True))
    ts = sum(-e * r.spin * P.d * w * w for e, r, w in zip(eff, P.rotors, speeds, strict=True))
    return tp / P.Jxx, tt / P.Jyy, ts / P.Jzz


@pytest.mark.parametrize(("motor", "signs"), [
    (0, (0, +1, +1)),  # front, CCW: nose drops (θ̈ > 0), less CW reaction: ψ̈ > 0
    (1, (-1, 0, -1)),  # left, CW: rolls right (φ̈ < 0), ψ̈ < 0
])
def test_a_70_percent_motor_rolls_pitches_and_yaws_as_physics_says(motor, signs):
    ds = _world([{"type": "motor", "motor": motor, "efficiency": 0.7, "start": 0.2}])
    quad = Quadrotor(P, pos=(0, 0, 3))
    _step(quad, ds, 0.0)
    assert quad.euler_acc() == pytest.approx((0, 0, 0), abs=1e-9)
    ds.apply(quad, 0.2)  # at rest (the step before left no rates): torques alone
    eff = [1.0] * 4
    eff[motor] = 0.7
    assert quad.efficiency == tuple(eff)
    acc = quad.euler_acc()
    expected = _expected_euler_acc(eff, quad.rotor_speeds)
    assert acc == pytest.approx(expected, rel=1e-6, abs=1e-6)
    for a, s in zip(acc, signs, strict=True):
        assert (a > 1e-3) if s > 0 else (a < -1e-3) if s < 0 else abs(a) < 1e-6
    thrust, _, _ = quad.thrust_torques()
    assert thrust == pytest.approx(P.b * sum(e * w * w for e, w in
                                             zip(eff, quad.rotor_speeds, strict=True)))
    assert quad.accel()[2] < 0.0  # 7.5 % less thrust: it sinks


def test_failed_motor_spins_down_and_efficiencies_multiply_and_end():
    ds = _world([{"type": "motor", "motor": 2, "efficiency": 0.0, "start": 0.0, "end": 0.2},
                 {"type": "motor", "motor": 3, "efficiency": 0.5, "start": 0.0},
                 {"type": "motor", "motor": 3, "efficiency": 0.5, "start": 0.1}])
    quad = Quadrotor(P, pos=(0, 0, 10))
    for k in range(150):
        _step(quad, ds, k * 1e-3)
    assert quad.efficiency == (1.0, 1.0, 0.0, 0.25)
    tau = P.time_constant
    w_expected = P.omega_min + (W0 - P.omega_min) * math.exp(-0.15 / tau)
    assert quad.rotor_speeds[2] == pytest.approx(w_expected, rel=1e-9)
    assert quad.motor_cmd[2] == 0.0
    for k in range(150, 250):
        _step(quad, ds, k * 1e-3)
    assert quad.efficiency == (1.0, 1.0, 1.0, 0.25) and quad.rotor_speeds[2] > 150.0


@pytest.mark.parametrize(("entry", "message"), [
    ({"type": "motor", "motor": 4, "efficiency": 0.7}, "motor: must be a rotor index 0..3"),
    ({"type": "motor", "motor": True, "efficiency": 0.7}, "motor: must be a rotor index"),
    ({"type": "motor", "motor": 0, "efficiency": 1.5}, "efficiency: must be in [0, 1]"),
    ({"type": "motor", "motor": 0}, "efficiency: missing"),
    ({"type": "payload_drop", "mass": 0.6}, "leaves the vehicle with mass -0.114 kg"),
    ({"type": "payload_drop", "mass": 0.1, "end": 5}, "end: a payload drop is for good"),
    ({"type": "payload_drop", "mass": -0.1}, "mass: must be > 0 kg"),
    ({"type": "payload_drop", "mass": 0.1, "inertia": [1, 2]}, "inertia: must be a list of 3"),
    ({"type": "mass_change", "delta_inertia": [0, 0, 0]}, "delta_mass: missing"),
    ({"type": "mass_change", "delta_mass": 0.1, "axis": "z"}, "axis: unknown key"),
])
def test_bad_vehicle_change_entries(entry, message):
    with pytest.raises(SimConfigError) as err:
        _world([{"type": "step", "axis": "x", "value": 0.0}, entry])
    text = str(err.value)
    assert text.startswith("v.yaml: disturbances[1]") and message in text and "\n" not in text


# --- flown: in process and through a real simulator process ----------------------------------

SCENARIO = """
name: drop
duration: 4
rates: {{physics: 1000, control: 500}}
vehicle: {vehicle}
initial_state: {{position: [0, 0, 1]}}
reference: {{type: hover, position: [0, 0, 1]}}
controller: {{name: pid}}
disturbances:
{entries}
"""


def _scenario(tmp_path, entries):
    from sim.vehicle import DEFAULT_VEHICLE

    path = tmp_path / "drop.yaml"
    path.write_text(SCENARIO.format(vehicle=DEFAULT_VEHICLE, entries=entries))
    return load_scenario(path)


def test_in_process_loop_flies_payload_drop_and_motor_fault(tmp_path):
    base = run_in_process(_scenario(tmp_path, "  []"))
    drop = run_in_process(_scenario(tmp_path, "  - {type: payload_drop, start: 2, mass: 0.12}"))
    motor = run_in_process(_scenario(tmp_path, "  - {type: motor, start: 2, motor: 0, "
                                               "efficiency: 0.7}"))
    after = base.t >= 2.0
    z_base, z_drop = base.pos[:, 2], drop.pos[:, 2]
    assert np.array_equal(z_base[~after], z_drop[~after])  # identical until the drop
    climb = float((z_drop - z_base)[after].max())
    print(f"\nin process: payload drop climbs {climb * 100:.1f} cm; 70 % motor 0: max |θ| "
          f"{np.abs(motor.euler[after, 1]).max():.3f} rad, max |ψ| "
          f"{np.abs(motor.euler[after, 2]).max():.3f} rad")
    assert climb > 0.005
    assert np.abs(motor.euler[after, 1]).max() > 10 * np.abs(base.euler[after, 1]).max()
    assert motor.diverged_at is None and drop.diverged_at is None


@pytest.mark.sitl
def test_sim_process_applies_payload_drop(start_sim, controller, tmp_path):  # noqa: F811
    scn = tmp_path / "s.yaml"
    scn.write_text("disturbances:\n  - {type: payload_drop, start: 0.2, mass: 0.1}\n"
                   "  - {type: wind_constant, velocity: [5, 0, 0], start: 0.1}\n")
    rec = tmp_path / "r.npz"
    sim = start_sim("--scenario", str(scn), "--duration", "0.4", "--ideal-sensors",
                    "--record", str(rec))
    c = controller(sim.port)
    c.hello()
    assert c.fly(lambda _s, _l: HOVER, sim=sim) == 200
    assert sim.wait() == 0
    r = np.load(rec)
    t, vz = r["t"], r["state"][:, 5]
    az = np.diff(vz) / np.diff(t)
    before = (t[:-1] > 0.05) & (t[:-1] < 0.199)
    late = t[:-1] > 0.3  # at hover rotor speed the lighter vehicle climbs: g(m/m' − 1) − drag
    assert np.abs(az[before]).max() < 1e-6
    m1 = P.mass - 0.1
    expected = P.g * (P.mass / m1 - 1.0) - P.drag_xyz[2] / m1 * vz[:-1][late]
    assert az[late] == pytest.approx(expected, rel=2e-3)
    d, k = r["disturbance"], np.rint(t * 500).astype(int)  # row k: D at t_k = k / 500 s
    assert d[k < 50, 0].max() == 0.0
    assert d[(k >= 50) & (k < 100), 0] == pytest.approx(P.drag_xyz[0] / P.mass * 5.0)
    assert d[k >= 100, 0] == pytest.approx(P.drag_xyz[0] / (P.mass - 0.1) * 5.0)
