"""Sensor models on known poses, noise statistics, the sensors schema, the world loader."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mavshared import codec, frames, scaling, units
from sim import sensors as S
from sim.errors import SimConfigError
from sim.model import Quadrotor
from sim.rotors import hover_command
from sim.vehicle import load_vehicle
from sim.world import load_world

ROOT = Path(__file__).resolve().parents[1]
HOME = S.Home(47.397742, 8.545594, 488.0)


class Pose:
    """A stand-in for the model: a given paper-frame state, specific force and rates."""

    def __init__(self, state=None, force_flu=(0.0, 0.0, 9.8), rates_flu=(0.0, 0.0, 0.0)):
        self.state = list(state or [0.0] * 12)
        self._f = force_flu
        self._w = rates_flu

    def specific_force_body(self):
        return self._f

    def body_rates(self):
        return self._w


def snap(state=None, **kw) -> S.Snapshot:
    return S.snapshot(Pose(state, **kw))


def ideal(rate: float = 500.0, **kw) -> S.Sensors:
    return S.Sensors(S.DEFAULT_SENSORS.ideal(), HOME, rate, seed=0, g=9.8, **kw)


def test_hovering_model_reads_minus_g_on_frd_z_with_all_fields_updated() -> None:
    p = load_vehicle()
    model = Quadrotor(p)
    for _ in range(50):
        model.step(1e-3, [hover_command(p)] * 4, (0.0,) * 6)
    f = ideal().hil_sensor_fields(0, 0, S.snapshot(model))
    assert f[1:4] == pytest.approx((0.0, 0.0, -p.g), abs=1e-6)
    assert f[4:7] == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert f[14] == S.ALL_BITS == 0x1FFF and f[15] == 0
    assert f[10] == pytest.approx(units.isa_pressure(HOME.alt) / 100.0, rel=1e-6)
    assert f[12] == pytest.approx(HOME.alt, abs=1e-3)
    assert f[13] == pytest.approx(units.isa_temperature(HOME.alt) - 273.15)


@pytest.mark.parametrize(
    "roll,pitch,yaw,expected",
    [
        (0.0, 0.0, 0.0, lambda b: (b[0], b[1], b[2])),
        (0.0, 0.0, math.pi / 2, lambda b: (b[1], -b[0], b[2])),  # nose east
        (math.pi / 2, 0.0, 0.0, lambda b: (b[0], b[2], -b[1])),  # right wing down
        (0.0, math.pi / 2 - 1e-9, 0.0, lambda b: (-b[2], b[1], b[0])),  # nose up
    ],
)
def test_magnetometer_follows_mavlink_attitude(roll, pitch, yaw, expected) -> None:
    phi, theta, psi = frames.euler_mav_to_paper(roll, pitch, yaw)
    state = [0.0] * 6 + [phi, theta, psi] + [0.0] * 3
    f = ideal().hil_sensor_fields(0, 0, snap(state))
    assert f[7:10] == pytest.approx(expected(S.DEFAULT_EARTH_FIELD), abs=1e-6)


def test_gyro_and_accel_are_frd() -> None:
    f = ideal().hil_sensor_fields(0, 0, snap(force_flu=(1.0, 2.0, 3.0), rates_flu=(0.1, 0.2, 0.3)))
    assert f[1:4] == (1.0, -2.0, -3.0) and f[4:7] == (0.1, -0.2, -0.3)


def test_gps_position_velocity_and_course_in_ned() -> None:
    # paper NWU: 100 m north, 50 m west, 20 m up; moving 1 m/s north, 2 m/s west, 3 m/s up
    state = [100.0, 50.0, 20.0, 1.0, 2.0, 3.0] + [0.0] * 6
    g = ideal().hil_gps_fields(123, snap(state))
    lat, lon = units.MapProjection(HOME.lat, HOME.lon).reproject(100.0, -50.0)
    assert g[0] == 123 and g[1] == 3
    assert g[2:5] == (scaling.deg_to_degE7(lat), scaling.deg_to_degE7(lon), 508000)
    assert g[8:11] == (100, -200, -300)
    assert g[7] == round(math.hypot(1, 2) * 100)
    assert g[11] == round(math.degrees(math.atan2(-2.0, 1.0)) * 100) % 36000
    assert g[12] == 10 and g[13] == 0 and g[14] == 0


def test_truth_attitude_rates_and_velocity() -> None:
    state = [0.0, 0.0, 5.0, 0.5, -0.5, 1.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0]
    t = ideal().truth_fields(7, snap(state, rates_flu=(0.1, 0.2, 0.3)))
    roll, pitch, yaw = frames.quat_to_euler(t[1])
    assert (roll, pitch, yaw) == pytest.approx(frames.euler_paper_to_mav(0.1, 0.2, 0.3))
    assert t[2:5] == (0.1, -0.2, -0.3)
    assert t[7] == 493000 and t[8:11] == (50, 50, -100)
    assert t[15] == scaling.mps2_to_mG(-9.8)
    # the fields pack into a valid frame
    (msg,) = codec.Decoder().feed(codec.Encoder(1, 25).hil_state_quaternion(*t))
    assert msg.alt == 493000


def test_odometry_is_the_unquantised_truth() -> None:
    state = [1.25, -2.5, 3.125, 0.5, -0.25, 1.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0]
    o = ideal().odometry_fields(9, snap(state, rates_flu=(0.1, 0.2, 0.3)))
    (msg,) = codec.Decoder().feed(codec.Encoder(1, 25).odometry(*o))
    assert (msg.x, msg.y, msg.z) == (1.25, 2.5, -3.125)  # NED, exact in float32
    assert (msg.vx, msg.vy, msg.vz) == (0.5, 0.25, -1.0)
    assert msg.frame_id == msg.child_frame_id == 1  # MAV_FRAME_LOCAL_NED
    assert math.isnan(msg.pose_covariance[0])


def test_slower_mag_and_baro_clear_their_bits_between_updates() -> None:
    cfg = S.parse_sensors({"mag": {"rate": 100}, "baro": {"rate": 50}}, "x.yaml",
                          default=S.DEFAULT_SENSORS.ideal())
    sen = S.Sensors(cfg, HOME, 500, 0, 9.8)
    bits = [sen.hil_sensor_fields(k, k * 2000, snap())[14] for k in range(10)]
    assert bits[0] == S.ALL_BITS
    assert bits[5] == S.ACCEL_BITS | S.GYRO_BITS | S.MAG_BITS
    assert all(b == S.ACCEL_BITS | S.GYRO_BITS for i, b in enumerate(bits) if i % 5)


def test_noise_statistics_bias_and_seed() -> None:
    cfg = S.parse_sensors(
        {"gyro": {"noise": 0.01, "bias": [0.1, 0.0, -0.1]},
         "accel": {"noise": 0.0, "bias_walk": 0.02}},
        "x.yaml", default=S.DEFAULT_SENSORS.ideal())
    n = 4000
    sen = S.Sensors(cfg, HOME, 500, seed=7, g=9.8)
    rows = np.array([sen.hil_sensor_fields(k, 0, snap())[1:7] for k in range(n)])
    gyro, acc = rows[:, 3:6], rows[:, 0:3]
    assert gyro.mean(axis=0) == pytest.approx([0.1, 0.0, -0.1], abs=2e-3)  # sensor axes, FRD
    assert gyro.std(axis=0) == pytest.approx([0.01] * 3, rel=0.1)
    # random walk: the drift's increments have σ = w √Δt and no white part
    inc = np.diff(acc - np.array([0.0, 0.0, -9.8]), axis=0)
    assert inc.std(axis=0) == pytest.approx([0.02 * math.sqrt(1 / 500)] * 3, rel=0.1)
    again = S.Sensors(cfg, HOME, 500, seed=7, g=9.8)
    assert again.hil_sensor_fields(0, 0, snap()) == tuple(
        S.Sensors(cfg, HOME, 500, seed=7, g=9.8).hil_sensor_fields(0, 0, snap()))
    other = S.Sensors(cfg, HOME, 500, seed=8, g=9.8)
    assert other.hil_sensor_fields(0, 0, snap()) != again.hil_sensor_fields(0, 0, snap())


def test_gps_noise_stream_is_independent_of_imu_stream() -> None:
    cfg = S.DEFAULT_SENSORS
    a = S.Sensors(cfg, HOME, 500, seed=3, g=9.8)
    b = S.Sensors(cfg, HOME, 500, seed=3, g=9.8)
    for _ in range(10):  # b draws IMU noise, a does not
        b.hil_sensor_fields(0, 0, snap())
    assert a.hil_gps_fields(0, snap()) == b.hil_gps_fields(0, snap())


@pytest.mark.parametrize(
    "section,needle",
    [
        ({"gyro": {"noice": 1}}, "sensors.gyro.noice: unknown key"),
        ({"gyro": {"noise": -1}}, "sensors.gyro.noise: must be >= 0"),
        ({"accel": {"bias": [1, 2]}}, "sensors.accel.bias: must be a number or a list of 3"),
        ({"gps": {"satellites": 1.5}}, "sensors.gps.satellites: must be an integer"),
        ({"gps": {"rate": 0}}, "sensors.gps.rate: must be > 0"),
        ({"gyro": {"rate": 100}}, "sensors.gyro.rate: the IMU runs at the sensor rate"),
        ({"sonar": {}}, "sensors.sonar: unknown key"),
        ([1, 2], "sensors: must be a mapping"),
        ({"baro": {"noise": "loud"}}, "sensors.baro.noise: must be a finite number"),
    ],
)
def test_sensor_section_errors_name_file_and_key(section, needle) -> None:
    with pytest.raises(SimConfigError) as err:
        S.parse_sensors(section, "scen.yaml")
    msg = str(err.value)
    assert msg.startswith("scen.yaml: ") and needle in msg and "\n" not in msg


def test_world_reads_the_paper_scenario() -> None:
    w = load_world(ROOT / "scenarios" / "paper-nominal.yaml")
    assert w.duration == pytest.approx(8 * math.pi)
    assert (w.physics_rate, w.control_rate, w.seed) == (1000, 500, 0)
    assert w.position == (0.8, 0.2, 0.8)
    assert w.params.name == "paper-quad" and w.home == S.Home()
    assert w.sensors == S.DEFAULT_SENSORS


def test_world_sensor_sections_vehicle_then_scenario(tmp_path: Path) -> None:
    vehicle = (ROOT / "scenarios" / "vehicles" / "paper-quad.yaml").read_text()
    (tmp_path / "v.yaml").write_text(vehicle + "sensors:\n  gyro: {noise: 0.5}\n"
                                     "  baro: {noise: 0.3}\n")
    (tmp_path / "s.yaml").write_text(
        "name: t\nvehicle: v.yaml\nhome: {lat: 10, lon: 20, alt: 5}\n"
        "sensors:\n  gyro: {bias: 0.01}\nseed: 9\ninitial_state: {euler: [0.1, 0, 0]}\n")
    w = load_world(tmp_path / "s.yaml")
    assert w.sensors.gyro == S.Noise(noise=0.5, bias=(0.01, 0.01, 0.01), bias_walk=4e-5)
    assert w.sensors.baro.noise == 0.3
    assert w.home == S.Home(10.0, 20.0, 5.0) and w.seed == 9 and w.euler == (0.1, 0.0, 0.0)


@pytest.mark.parametrize(
    "text,needle",
    [
        ("name: t\ninitial_state: {pos: [0, 0, 0]}\n", "initial_state.pos: unknown key"),
        ("name: t\nhome: {lat: 95}\n", "home.lat: must be in"),
        ("name: t\nseed: -1\n", "seed: must be an integer"),
        ("name: t\nduration: 'forever'\n", "duration: not a number"),
        ("name: t\nvehicle: nope.yaml\n", "vehicle file not found"),
        ("name: t\ndisturbances: 3\n", "disturbances: must be a list"),
        ("name: [t\n", "not valid YAML"),
    ],
)
def test_world_errors_are_one_line(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SimConfigError) as err:
        load_world(path)
    assert needle in str(err.value) and "\n" not in str(err.value)
