"""FORITSM's identities: σ = U1 + D (eqs. 24, 85-86), σ(0) = 0, the D^(β-1) composition
(NOTES 7) and the reduction to Feng 2014 (Λ = 0, λ = 1, K_f = 0).

The per-axis plant used here is ``ë = F + G U + D`` for every channel: a point
mass driven by the virtual input ``P`` that the command's ``(T, φ_d, θ_d)``
realise (eqs. 50-52 forward, an ideal inner loop) and the attitude part of
eq. (49) driven by the torques. Its "sensor" reports ``ë`` at the sample, i.e.
with the input held over the previous step: the controller's σ_k therefore sees
``U_{k-1}``, and the exact discrete form of eq. (24) is
``σ_k = U1_{k-1} + D_k + (U0_{k-1} − U0_k)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fomav.control import apply_overrides, default_gains, load_controller
from fomav.control.airframe import load_airframe
from fomav.control.base import Reference, VehicleState
from fomav.control.foritsm import Foritsm
from fomav.control.sliding import AXES, model_drift
from fomav.fractional import FractionalIntegral
from mavshared.frames import euler_to_matrix

DT = 0.002
AF = load_airframe()


def dist(t: float) -> tuple[float, ...]:
    """Smooth disturbances of the paper's kind (eq. 101-102 shape, small amplitude)."""
    return (0.3 * math.sin(2 * t), 0.2 * math.cos(3 * t), 0.4 * math.sin(t),
            1.0 * math.sin(5 * t), 0.8 * math.cos(4 * t), 0.5 * math.sin(3 * t))


def helix(t: float) -> Reference:
    w = 0.6
    return Reference(
        pos=(0.5 * math.sin(w * t), 0.5 - 0.5 * math.cos(w * t), 0.1 * t),
        vel=(0.5 * w * math.cos(w * t), 0.5 * w * math.sin(w * t), 0.1),
        acc=(-0.5 * w * w * math.sin(w * t), 0.5 * w * w * math.cos(w * t), 0.0),
        yaw=0.2 * math.sin(0.5 * t), yaw_rate=0.1 * math.cos(0.5 * t),
        yaw_acc=-0.05 * math.sin(0.5 * t),
    )


class AxisPlant:
    """``ë = F + G U + D`` per channel, ZOH input, 10 semi-implicit Euler substeps."""

    def __init__(self) -> None:
        self.y = [0.0] * 6
        self.dy = [0.0] * 6
        self.u = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # P (hover: 0) and torques

    def acc(self, t: float) -> list[float]:
        f = model_drift(AF, self.dy[:3], self.dy[3:], 0.0)
        j = (1.0, 1.0, 1.0, AF.Jxx, AF.Jyy, AF.Jzz)
        d = dist(t)
        return [f[i] + self.u[i] / j[i] + d[i] for i in range(6)]

    def state(self, t: float) -> VehicleState:
        a = self.acc(t)
        return VehicleState(t=t, pos=tuple(self.y[:3]), vel=tuple(self.dy[:3]),
                            acc=tuple(a[:3]), euler=tuple(self.y[3:]),
                            euler_rate=tuple(self.dy[3:]), euler_acc=tuple(a[3:]))

    def apply(self, cmd) -> None:
        phi, theta, _ = cmd.attitude_target
        r = euler_to_matrix(phi, theta, self.y[5])
        k = cmd.thrust / AF.mass
        p = (r[0][2] * k, r[1][2] * k, r[2][2] * k - AF.g)  # eqs. (50)-(52)
        self.u = [*p, *cmd.torque]

    def advance(self, t: float) -> None:
        h = DT / 10
        for j in range(10):
            a = self.acc(t + j * h)
            for i in range(6):
                self.dy[i] += h * a[i]
                self.y[i] += h * self.dy[i]


def run_axis_plant(ctrl, steps: int) -> list[dict[str, float]]:
    plant = AxisPlant()
    out = []
    for k in range(steps):
        t = k * DT
        cmd = ctrl.update(plant.state(t), helix(t))
        rec = dict(cmd.internals)
        rec.update({f"D_{a}": dist(t)[i] for i, a in enumerate(AXES)})
        out.append(rec)
        plant.apply(cmd)
        plant.advance(t)
    return out


def test_sigma_equals_u1_plus_d_along_a_run():
    """Eq. (24)/(85)-(86). Exact in its discrete form; within one step's change of U0
    and U1 (the one-step delay of a measured ë) in the continuous form."""
    ctrl = load_controller("foritsm", AF, DT)
    log = run_axis_plant(ctrl, 3000)  # 6 s
    assert max(r[f"sat_{a}"] != 0 for r in log for a in AXES) == 0, "test must stay unsaturated"
    for a in AXES:
        exact = [abs(log[k][f"sigma_{a}"] - (log[k - 1][f"U1_{a}"] + log[k][f"D_{a}"]
                                               + log[k - 1][f"U0_{a}"] - log[k][f"U0_{a}"]))
                 for k in range(1, len(log))]
        assert max(exact) < 1e-9, a
        resid = [abs(log[k][f"sigma_{a}"] - log[k][f"U1_{a}"] - log[k][f"D_{a}"])
                 for k in range(1, len(log))]
        step_change = [abs(log[k][f"U_{a}"] - log[k - 1][f"U_{a}"]) + abs(
            log[k][f"U1_{a}"] - log[k - 1][f"U1_{a}"]) for k in range(1, len(log))]
        assert max(r - c for r, c in zip(resid, step_change, strict=True)) < 1e-9, a
        # not trivial: σ is driven to ~0 (sliding) because U1 learns -D (eq. 85)
        u1 = np.array([r[f"U1_{a}"] for r in log[500:]])
        d = np.array([r[f"D_{a}"] for r in log[500:]])
        assert np.corrcoef(u1, -d)[0, 1] > 0.95, a
        assert np.max(np.abs(u1 + d)) < 0.25 * np.max(np.abs(d)), a


class PrintedDragSign(Foritsm):
    """FORITSM with the drift of the other sign (its ``drift`` hook overridden)."""

    def drift(self, vel, rates, omega_r):
        return tuple(-x for x in super().drift(vel, rates, omega_r))


def test_sigma_identity_breaks_with_the_printed_drag_sign():
    """The test above can fail: a controller whose drift model disagrees with the plant
    (the printed ``-ϑ/m ẋ`` in U0, NOTES 2) violates it."""
    log = run_axis_plant(PrintedDragSign(AF, default_gains("foritsm"), DT), 1500)
    worst = max(abs(log[k]["sigma_x"] - (log[k - 1]["U1_x"] + log[k]["D_x"]
                                         + log[k - 1]["U0_x"] - log[k]["U0_x"]))
                for k in range(1, len(log)))
    assert worst > 1e-3


def test_sigma_zero_at_start_without_error_or_disturbance():
    """σ(0) = 0 (eq. 18 / Remark 1) at rest on the reference; with D(0) ≠ 0, σ(0) = D(0)."""
    ctrl = load_controller("foritsm", AF, DT)
    cmd = ctrl.update(VehicleState(t=0.0), Reference())
    for a in AXES:
        assert cmd.internals[f"sigma_{a}"] == 0.0
        assert cmd.internals[f"e_{a}"] == 0.0
    ctrl.reset()
    d = dist(0.4)
    cmd = ctrl.update(VehicleState(t=0.0, acc=d[:3], euler_acc=d[3:]), Reference())
    for i, a in enumerate(AXES):
        assert cmd.internals[f"sigma_{a}"] == pytest.approx(d[i], abs=1e-12)


def test_sigma_zero_at_start_on_the_sim_model():
    """Same on the paper's model: rotors at hover speed, vehicle at rest on the reference."""
    from sim.model import Quadrotor
    from sim.vehicle import load_vehicle

    q = Quadrotor(load_vehicle())
    ctrl = load_controller("foritsm", AF, DT)
    st = VehicleState(t=0.0, pos=q.pos, vel=q.vel, acc=q.accel(), euler=q.euler,
                      euler_rate=q.euler_rate, euler_acc=q.euler_acc())
    cmd = ctrl.update(st, Reference())
    assert max(abs(cmd.internals[f"sigma_{a}"]) for a in AXES) < 1e-12


def test_d_beta_minus_one_composition_is_the_plain_integral():
    """NOTES 7: I^(1-β) I^β x = I^1 x (β cancels), with the controller's own operators."""
    n = 5000  # 10 s
    t = np.arange(n) * DT
    x = np.sign(np.sin(1.3 * t)) * np.abs(np.sin(1.3 * t)) ** 0.2  # sig(S)^α with α = 0.2
    plain = FractionalIntegral(1.0, DT)
    for beta in (0.2, 0.5, 0.8):
        gains = apply_overrides(default_gains("foritsm"),
                                {f"axes.{a}.beta": beta for a in AXES})
        ctrl = Foritsm(AF, gains, DT)
        plain.reset()
        err = 0.0
        for k in range(n):
            ref = plain.step(float(x[k]))
            _, comp = ctrl._ops.integrals(np.full(6, x[k]))
            ctrl._ops.filter(np.zeros(6))
            err = max(err, float(np.max(np.abs(comp - ref))))
        # product-trapezoid error of a kinked input, plus the SOE kernel tolerance
        assert err < 2e-3, (beta, err)


def test_fused_bank_is_the_three_library_operators_in_series():
    """FractionalBank == FractionalIntegral(β) -> FractionalIntegral(1-β), and
    FractionalFilter(λ, T), each from fomav.fractional, on the same inputs."""
    from fomav.control.foritsm import FractionalBank
    from fomav.fractional import FractionalFilter

    beta = [0.2, 0.35, 0.5, 0.6, 0.75, 0.9]
    lam = [0.5, 0.7, 0.9, 1.0, 0.8, 0.6]
    t_ = [0.0, 0.2, 1.0, 3.0, 0.5, 10.0]
    bank = FractionalBank(beta, lam, t_, DT)
    i1 = FractionalIntegral(beta, DT, channels=6)
    i2 = FractionalIntegral([1 - b for b in beta], DT, channels=6)
    flt = FractionalFilter(lam, t_, DT, channels=6)
    rng = np.random.default_rng(3)
    for _ in range(3000):
        x, e = rng.normal(size=6), np.sign(rng.normal(size=6))
        s_i, inner = bank.integrals(x)
        u = bank.filter(e)
        ref_si = i1.step(x).copy()
        assert np.allclose(s_i, ref_si, rtol=1e-12, atol=1e-12)
        assert np.allclose(inner, i2.step(ref_si), rtol=1e-12, atol=1e-12)
        assert np.allclose(u, flt.step(e), rtol=1e-12, atol=1e-12)


def test_beta_barely_changes_the_closed_loop():
    """Consequence of NOTES 7: only the discretisation sees β."""
    runs = {}
    for beta in (0.3, 0.7):
        gains = apply_overrides(default_gains("foritsm"),
                                {f"axes.{a}.beta": beta for a in AXES})
        log = run_axis_plant(Foritsm(AF, gains, DT), 1500)
        runs[beta] = np.array([[r[f"e_{a}"] for a in AXES] for r in log])
    diff = np.max(np.abs(runs[0.3] - runs[0.7]))
    scale = np.max(np.abs(runs[0.3]))
    assert diff < 0.01 * scale, (diff, scale)


def feng_like_gains() -> dict:
    """FORITSM carrying Feng 2014's own gains, with Λ = 0, λ = 1, K_f = 0: the reduction.

    Built from the Feng gains file so the comparison holds whatever the tuner wrote."""
    feng = default_gains("feng2014")
    over = {f"command_filter.{k}": v for k, v in feng["command_filter"].items()}
    over.update({f"limits.{k}": v for k, v in feng["limits"].items()})
    for a in AXES:
        over.update({f"axes.{a}.{k}": v for k, v in feng["axes"][a].items()})
        over.update({f"axes.{a}.Lambda": 0.0, f"axes.{a}.lam": 1.0, f"axes.{a}.K_f": 0.0})
    return apply_overrides(default_gains("foritsm"), over)


def replay(ctrl, states, refs) -> list[dict[str, float]]:
    return [ctrl.update(st, rf).internals for st, rf in zip(states, refs, strict=True)]


def test_foritsm_reduces_to_feng2014_step_by_step():
    """Λ = 0, λ = 1, K_f = 0: on the same measured states, FORITSM's U1 (the fractional
    filter at λ = 1 is the Tustin lag) and Feng's (exact lag, input at the step's end)
    differ only by the discretisation: at most one step of the switching gain
    (Υ_d + Υ_T + ζ_0) dt plus the lag's T dt share. The default FORITSM is far from it.
    Channels x, y, z, ψ only: φ_d, θ_d come from each controller's own outer loop, so
    replayed states do not fix the inner surfaces (their U1 would random-walk apart)."""
    plant_ctrl = load_controller("feng2014", AF, DT)
    plant = AxisPlant()
    states, refs = [], []
    for k in range(2000):
        t = k * DT
        st, rf = plant.state(t), helix(t)
        states.append(st)
        refs.append(rf)
        plant.apply(plant_ctrl.update(st, rf))
        plant.advance(t)
    feng = replay(load_controller("feng2014", AF, DT), states, refs)
    reduced = replay(Foritsm(AF, feng_like_gains(), DT), states, refs)
    full = replay(load_controller("foritsm", AF, DT), states, refs)
    g = feng_like_gains()["axes"]
    for a in ("x", "y", "z", "psi"):
        bound = (g[a]["Upsilon_d"] + g[a]["Upsilon_T"] + g[a]["zeta0"]) * DT * 1.05
        d_red = max(abs(x[f"U1_{a}"] - y[f"U1_{a}"]) for x, y in zip(reduced, feng, strict=True))
        d_full = max(abs(x[f"U_{a}"] - y[f"U_{a}"]) for x, y in zip(full, feng, strict=True))
        assert d_red <= bound, (a, d_red, bound)
        assert d_full > 3 * bound, (a, d_full, bound)


def test_foritsm_reduces_to_feng2014_on_the_axis_plant():
    """Closed loop on the per-axis plant: same tracking errors up to the chattering
    level the switching leaves (attitude errors here are below 1e-3 rad)."""
    a = run_axis_plant(Foritsm(AF, feng_like_gains(), DT), 2500)
    b = run_axis_plant(load_controller("feng2014", AF, DT), 2500)
    for i, ax in enumerate(AXES):
        ea = np.array([r[f"e_{ax}"] for r in a])
        eb = np.array([r[f"e_{ax}"] for r in b])
        floor = 1e-4 if i < 3 else 2e-3
        assert np.max(np.abs(ea - eb)) < 0.02 * np.max(np.abs(eb)) + floor, ax


def test_foritsm_reduces_to_feng2014_on_the_sim_model():
    """Same comparison in closed loop with the paper's model and the full stack."""
    from test_control_flight import fly

    ra = fly("foritsm", helix, 5.0, gains=feng_like_gains())
    rb = fly("feng2014", helix, 5.0)
    diff = np.max(np.abs(ra.pos - rb.pos))
    err = np.max(np.abs(ra.pos - ra.ref))
    assert diff < 0.05 * err + 2e-4, (diff, err)


def test_finish_step_changes_nothing_but_when_the_work_is_done():
    """``finish_step()`` after each update (the SITL FC, after the actuator send) gives
    bit-identical commands to leaving the memory update to the next update (in process),
    also across a reset (the ground hold resets every step)."""
    plant = AxisPlant()
    states, refs = [], []
    for k in range(1500):
        t = k * DT
        states.append(plant.state(t))
        refs.append(helix(t))
        plant.advance(t)
    lazy, eager = load_controller("foritsm", AF, DT), load_controller("foritsm", AF, DT)
    for k, (st, rf) in enumerate(zip(states, refs, strict=True)):
        if k == 700:
            lazy.reset()
            eager.reset()
        a, b = lazy.update(st, rf), eager.update(st, rf)
        eager.finish_step()
        assert (a.thrust, a.torque, a.internals) == (b.thrust, b.torque, b.internals), k


class DoubledIntegral(Foritsm):
    """FORITSM whose Python ``_integral`` doubles the compiled one's."""

    def _integral(self, s, sat):
        return [2.0 * v for v in super()._integral(s, sat)]


class Unchanged(Foritsm):
    """A Python subclass overriding no hook: the compiled hooks' results."""


def _hook_run(ctrl, steps: int = 300) -> list[tuple]:
    return [(r["U0_x"], r["U1_z"], r["sigma_phi"]) for r in run_axis_plant(ctrl, steps)]


def test_python_overrides_of_the_hooks_are_called():
    """The step calls FORITSM's hooks on C doubles unless a Python subclass or the instance
    overrides ``_integral`` or ``_switching``: those overrides run (and change the flight);
    a subclass that overrides neither flies bit for bit as FORITSM."""
    gains = default_gains("foritsm")
    plain = _hook_run(Foritsm(AF, gains, DT))
    assert _hook_run(Unchanged(AF, gains, DT)) == plain
    doubled = _hook_run(DoubledIntegral(AF, gains, DT))
    assert doubled != plain
    calls = []
    one = Foritsm(AF, gains, DT)
    base = one._switching

    def switching(sigma, sat):
        calls.append(1)
        return base(sigma, sat)

    one._switching = switching  # on the instance
    assert _hook_run(one) == plain and len(calls) == 300
