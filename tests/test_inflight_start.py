"""A scenario that starts in the air starts as a vehicle already in flight (issue: the scores
of payload-drop measured a fall at the start, the FC's height estimate 0.52 m off at its
first GPS fix). The estimator starts converged where the scenario puts the vehicle; the
controller starts in its hover state (zero error memories, the stack's rotor model at hover
speed), so its first command is the hover thrust.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from fomav.control.airframe import load_airframe
from fomav.estimator.position import KalmanNoise, PositionFilter, steady_covariance
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import run_sitl

ROOT = Path(__file__).resolve().parents[1]
PAYLOAD = ROOT / "scenarios" / "payload-drop.yaml"


def test_an_in_flight_filter_takes_a_bad_first_fix_as_one_fix_among_many():
    """Cold, the first fix defines the height (and the baro datum); in flight it is one fix."""
    cold, warm = PositionFilter(), PositionFilter()
    warm.start_in_flight((0.0, 0.0, 1.5), (0.0, 0.0, 0.0))
    for f in (cold, warm):
        f.baro(1.5 + 3.0)  # baro datum 3 m off the GPS altitude: the filter must not care
        f.gps((0.0, 0.0, 2.02), (0.0, 0.0, 0.0), 0.3, 0.3)  # the 0.52 m first fix
    assert cold.position()[2] == pytest.approx(2.02, abs=0.01)
    assert abs(warm.position()[2] - 1.5) < 0.1 and warm.baro_offset == pytest.approx(3.0, abs=0.01)


def test_steady_covariance_is_below_a_fix_and_the_same_every_time():
    p = steady_covariance(KalmanNoise())
    assert p == steady_covariance(KalmanNoise())
    assert all(0.0 < axis[0] < 0.3**2 / 4 for axis in p)  # a fix moves it a fifth at most
    assert p[2][0] < p[0][0]  # the baro helps z


@pytest.mark.sitl
def test_payload_drop_starts_in_flight_through_the_pair():
    """Lockstep, 3 s: estimator within 0.2 m from the first step, no fall, hover thrust first."""
    sc = load_scenario(PAYLOAD)
    hover = load_airframe(sc.vehicle).hover_thrust
    for controller in ("foritsm", "pid"):
        r = run_sitl(sc, controller=controller, duration=3.0)
        fc = r.meta["fc"]
        print(f"{controller}: est_pos_max {fc['est_pos_max']:.3f} m, lowest z "
              f"{r.pos[:, 2].min():.3f} m, first thrust {r.thrust[0]:.3f} N (hover {hover:.3f})")
        assert fc["est_pos_max"] <= 0.2  # 0.519 m at the first fix before
        assert r.pos[:, 2].min() > 1.4  # the loaded vehicle fell to 1.15-1.19 m before
        assert r.thrust[0] == pytest.approx(hover, rel=0.05)  # 3.3 N / 0.9 N before
