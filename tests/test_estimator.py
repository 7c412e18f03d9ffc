"""The FC's estimator on synthetic sensor data built with the frames module.

The motion is analytic (known position, velocity, acceleration, attitude and
body rates), the sensors are what ideal or noisy instruments would read of it,
and the errors are bounded against the analytic truth.
"""

from __future__ import annotations

import math
import random

import pytest

from fomav.estimator.attitude import MahonyFilter, initial_attitude, quat_to_matrix
from fomav.estimator.estimator import Estimator
from fomav.estimator.position import AxisKF, KalmanNoise
from fomav.estimator.state import make_state, world_acc
from mavshared import frames as fr

G = 9.8
# Earth field at home, NWU, gauss: 2° east declination, 63° inclination (down).
DECL = math.radians(2.0)
_H, _Z = 0.21 * math.cos(math.radians(63)), -0.21 * math.sin(math.radians(63))
MAG_WORLD = (_H * math.cos(DECL), -_H * math.sin(DECL), _Z)


def motion(t: float):
    """Analytic pose: a 3 m circle at 0.5 rad/s with bobbing height, wobbling attitude."""
    w = 0.5
    pos = (3 * math.cos(w * t), 3 * math.sin(w * t), 2 + 0.3 * math.sin(t))
    vel = (-3 * w * math.sin(w * t), 3 * w * math.cos(w * t), 0.3 * math.cos(t))
    acc = (-3 * w * w * math.cos(w * t), -3 * w * w * math.sin(w * t), -0.3 * math.sin(t))
    euler = (0.15 * math.sin(1.3 * t), -0.1 * math.cos(0.9 * t), 0.4 * t)
    rates = (0.15 * 1.3 * math.cos(1.3 * t), 0.1 * 0.9 * math.sin(0.9 * t), 0.4)
    return pos, vel, acc, euler, rates


def sensors(t: float, rng: random.Random | None, gyro_bias=(0.0, 0.0, 0.0)):
    """Gyro, specific force and field in FLU for the analytic motion at ``t``."""
    pos, vel, acc, euler, rates = motion(t)
    r = fr.euler_to_matrix(*euler)
    omega = fr.euler_rates_to_body_rates(euler[0], euler[1], rates)
    f = fr.world_to_body(r, (acc[0], acc[1], acc[2] + G))
    m = fr.world_to_body(r, MAG_WORLD)
    n = (lambda s: rng.gauss(0.0, s)) if rng else (lambda s: 0.0)
    gyro = tuple(o + b + n(0.003) for o, b in zip(omega, gyro_bias, strict=True))
    f = tuple(x + n(0.05) for x in f)
    m = tuple(x + n(0.002) for x in m)
    return gyro, f, m, pos, vel, euler


def angle_error(a: float, b: float) -> float:
    return abs(fr.wrap_pi(a - b))


@pytest.mark.parametrize("euler", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0), (-0.5, 0.4, -2.5),
                                   (0.1, 0.1, 3.0)])
def test_initial_attitude_recovers_known_poses(euler):
    r = fr.euler_to_matrix(*euler)
    f = fr.world_to_body(r, (0.0, 0.0, G))
    m = fr.world_to_body(r, MAG_WORLD)
    got = fr.quat_to_euler(initial_attitude(f, m, DECL))
    for a, b in zip(got, euler, strict=True):
        assert angle_error(a, b) < 1e-9


def test_make_state_and_world_acc_on_a_known_pose():
    euler = (0.2, -0.3, 0.7)
    q = fr.quat_mav_to_paper(fr.euler_to_quat(*fr.euler_paper_to_mav(*euler)))
    r = fr.euler_to_matrix(*euler)
    for row_q, row_r in zip(quat_to_matrix(q), r, strict=True):
        assert all(abs(x - y) < 1e-12 for x, y in zip(row_q, row_r, strict=True))
    f = fr.world_to_body(r, (1.0, -2.0, 0.5 + G))
    assert all(abs(x - y) < 1e-12 for x, y in zip(world_acc(q, f, G), (1.0, -2.0, 0.5),
                                                  strict=True))
    rates = (0.1, -0.2, 0.3)
    omega = fr.euler_rates_to_body_rates(euler[0], euler[1], rates)
    s = make_state(1.5, q, (1, 2, 3), (4, 5, 6), omega, (0, 0, 0))
    assert all(abs(x - y) < 1e-12 for x, y in zip(s.euler, euler, strict=True))
    assert all(abs(x - y) < 1e-12 for x, y in zip(s.euler_rate, rates, strict=True))


def test_mahony_converges_from_a_wrong_start_and_learns_the_gyro_bias():
    bias = (0.02, -0.015, 0.01)
    filt = MahonyFilter(G, declination=DECL)
    dt = 0.002
    euler_true = (0.1, -0.05, 0.8)
    r = fr.euler_to_matrix(*euler_true)
    f = fr.world_to_body(r, (0.0, 0.0, G))
    m = fr.world_to_body(r, MAG_WORLD)
    filt.reset(fr.world_to_body(fr.euler_to_matrix(0.4, 0.3, -0.5), (0.0, 0.0, G)),
               fr.world_to_body(fr.euler_to_matrix(0.4, 0.3, -0.5), MAG_WORLD))
    for _ in range(int(60 / dt)):
        filt.update(dt, bias, f, m)
    got = fr.quat_to_euler(filt.q)
    assert max(angle_error(a, b) for a, b in zip(got, euler_true, strict=True)) < 2e-3
    assert max(abs(a - b) for a, b in zip(filt.bias, bias, strict=True)) < 2e-3


def run_estimator(duration: float, rng: random.Random | None, gyro_bias=(0.0, 0.0, 0.0)):
    """Feed 500 Hz IMU + baro and 10 Hz GPS of the analytic motion; return error maxima."""
    est = Estimator(G, declination=DECL)
    dt = 0.002
    n_gps = 50
    errs = {"pos": [], "vel": [], "att": [], "rate": [], "acc": []}
    for k in range(int(duration / dt)):
        t = k * dt
        gyro, f, m, pos, vel, euler = sensors(t, rng, gyro_bias)
        noisy = (lambda s: rng.gauss(0.0, s)) if rng else (lambda s: 0.0)
        if k % n_gps == 0:
            est.gps(t, tuple(p + noisy(0.3) for p in pos), tuple(v + noisy(0.1) for v in vel),
                    0.3 if rng else 0.0, 0.3 if rng else 0.0)
        est.sensor(t, gyro, f, m, pos[2] + 488.0 + noisy(0.3), dt)
        if not est.ready or t < 10.0:
            continue
        s = est.state()
        _, _, acc, _, rates = motion(t)
        errs["pos"].append(math.dist(s.pos, pos))
        errs["vel"].append(math.dist(s.vel, vel))
        errs["att"].append(max(angle_error(a, b) for a, b in zip(s.euler, euler, strict=True)))
        errs["rate"].append(max(abs(a - b) for a, b in zip(s.euler_rate, rates, strict=True)))
        errs["acc"].append(math.dist(s.acc, acc))
    rms = {k: math.sqrt(sum(e * e for e in v) / len(v)) for k, v in errs.items()}
    mx = {k: max(v) for k, v in errs.items()}
    return rms, mx


def test_estimator_is_exact_on_ideal_sensors():
    rms, mx = run_estimator(20.0, None)
    # Not zero: the attitude filter's kinematic acceleration is a lagged GPS
    # velocity derivative (0.75 m/s^2 turning at 0.5 rad/s here), so tilt errs
    # by about a degree, and that leaks into the acceleration (docs/fc.md).
    assert mx["att"] < math.radians(1.5), mx
    assert mx["pos"] < 0.05, mx
    assert mx["vel"] < 0.1, mx
    assert mx["rate"] < 0.01, mx
    assert mx["acc"] < 0.2, mx


def test_estimator_errors_bounded_with_noise_and_gyro_bias():
    rms, mx = run_estimator(40.0, random.Random(7), gyro_bias=(0.01, -0.01, 0.005))
    assert rms["att"] < math.radians(1.5), rms
    assert rms["pos"] < 0.25, rms
    assert rms["vel"] < 0.15, rms
    assert mx["att"] < math.radians(3.0), mx


def test_axis_kalman_filter_learns_an_accelerometer_bias():
    kf = AxisKF(KalmanNoise())
    dt, bias = 0.002, 0.3
    for k in range(int(60 / dt)):
        kf.predict(bias, dt)  # at rest: measured acceleration is the bias only
        if k % 50 == 0:
            kf.update_position(0.0, 0.3**2)
            kf.update_velocity(0.0, 0.1**2)
    assert abs(kf.b - bias) < 0.02
    assert abs(kf.p) < 0.05 and abs(kf.v) < 0.05


def test_frames_without_imu_updates_hold_the_last_samples():
    """An IMU dropout (fields_updated bits clear, values garbage) neither tilts nor
    throws the estimate: gyro held, no tilt correction, world acceleration held."""
    clean, dropped = Estimator(G, declination=DECL), Estimator(G, declination=DECL)
    dt = 0.002
    for k in range(int(12.0 / dt)):
        t = k * dt
        gyro, f, m, pos, vel, _ = sensors(t, None)
        for est in (clean, dropped):
            if k % 50 == 0:
                est.gps(t, pos, vel, 0.1, 0.1)
        out = 10.0 <= t < 10.2  # 0.2 s without accelerometer and gyro samples
        clean.sensor(t, gyro, f, m, pos[2] + 488.0, dt)
        dropped.sensor(t, None if out else gyro, None if out else f, m, pos[2] + 488.0, dt)
    a, b = clean.state(), dropped.state()
    assert math.dist(a.pos, b.pos) < 0.05
    assert max(angle_error(x, y) for x, y in zip(a.euler, b.euler, strict=True)) \
        < math.radians(1.0)
    # and a dropout before the first accelerometer sample waits instead of starting
    late = Estimator(G)
    late.sensor(0.0, (0.0, 0.0, 0.0), None, None, None, dt)
    assert not late.attitude.initialised


def test_hil_sensor_bits_decide_which_imu_fields_count():
    """Real HIL_SENSOR frames: while the accelerometer and gyro bits are clear, their
    (garbage) values are not used and the frames are counted as held."""
    from fomav.fc.sources import EstimatedSource, Home
    from mavshared import codec

    enc, dec = codec.Encoder(codec.SIM_SYSID, codec.SIM_COMPID), codec.Decoder()
    src = EstimatedSource(G, Home(47.397742, 8.545594, 488.0), 0.002)
    for k in range(3000):
        t = k * 2000
        dropout = 2000 <= k < 2100
        acc, gyro = ((0.0, 0.0, 0.0), (1.0, -1.0, 1.0)) if dropout else ((0.0, 0.0, -G),
                                                                          (0.0, 0.0, 0.0))
        bits = 0x1FFF & ~0x3F if dropout else 0x1FFF
        data = enc.hil_sensor(t, *acc, *gyro, 0.21, 0.01, 0.43, 950.0, 0.0, 489.0, 15.0, bits)
        if k % 50 == 0:
            data += enc.hil_gps(t, 3, 473977420, 85455940, 489000, 30, 40, 0, 0, 0, 0, 0, 10)
        for m in dec.feed(data):
            (src.sensor if m.msgid == codec.MSG_HIL_SENSOR else src.gps)(m)
    s = src.state(6.0)
    assert src.held == {"gyro": 100, "accel": 100} and src.rejected == 0
    assert max(abs(s.euler[0]), abs(s.euler[1])) < math.radians(0.5), s.euler
    assert abs(s.pos[2] - 1.0) < 0.2 and math.hypot(s.pos[0], s.pos[1]) < 0.2, s.pos


def test_dead_reckoning_without_gps_keeps_the_tilt():
    """GPS lost for 5 s on the accelerating circle: the attitude runs on the gyro (the
    kinematic acceleration is unknown), so tilt and dead-reckoned position stay close."""
    est = Estimator(G, declination=DECL)
    dt = 0.002
    worst_att = worst_pos = 0.0
    for k in range(int(25.0 / dt)):
        t = k * dt
        gyro, f, m, pos, vel, euler = sensors(t, None)
        if k % 50 == 0 and not 20.0 <= t < 25.0:
            est.gps(t, pos, vel, 0.1, 0.1)
        est.sensor(t, gyro, f, m, pos[2] + 488.0, dt)
        if t >= 20.0:
            s = est.state()
            assert est.gps_lost(t) == (t - 19.9 > 0.35 + 1e-9)  # the last fix: 19.9 s
            worst_att = max(worst_att, max(angle_error(a, b)
                                           for a, b in zip(s.euler, euler, strict=True)))
            worst_pos = max(worst_pos, math.dist(s.pos, pos))
    # measured 1.6 deg, 2.0 m (the tilt error of ~1 deg at the loss stays, docs/fc.md);
    # correcting the tilt with the stale kinematic acceleration gave 5.6 deg, 4.7 m
    assert worst_att < math.radians(2.5), math.degrees(worst_att)
    assert worst_pos < 3.0, worst_pos
