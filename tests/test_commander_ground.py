"""The simulator's ground contact that landed/takeoff/land rely on (sim/model.py)."""

from __future__ import annotations

from sim.model import Quadrotor
from sim.vehicle import load_vehicle


def _model(z: float = 0.0) -> Quadrotor:
    m = Quadrotor(load_vehicle(), pos=(0.0, 0.0, z))
    m.ground_z = 0.0
    return m


def test_disarmed_vehicle_rests_and_accelerometer_reads_g() -> None:
    m = _model()
    for _ in range(2000):
        m.step(1e-3, [0.0] * 4, (0.0,) * 6)
    assert m.pos[2] == 0.0 and m.vel == (0.0, 0.0, 0.0)
    assert m.on_ground
    fx, fy, fz = m.specific_force_body()
    assert abs(fx) < 1e-12 and abs(fy) < 1e-12 and abs(fz - m.params.g) < 1e-12


def test_full_thrust_lifts_off_and_falling_vehicle_stops_at_ground() -> None:
    m = _model()
    for _ in range(300):
        m.step(1e-3, [0.6] * 4, (0.0,) * 6)
    assert m.pos[2] > 0.01 and not m.on_ground
    f = _model(z=1.0)
    for _ in range(1500):
        f.step(1e-3, [0.0] * 4, (0.0,) * 6)
    assert f.pos[2] == 0.0 and f.on_ground


def test_no_ground_by_default_is_free_flight() -> None:
    m = Quadrotor(load_vehicle())
    for _ in range(100):
        m.step(1e-3, [0.0] * 4, (0.0,) * 6)
    assert m.pos[2] < 0.0
