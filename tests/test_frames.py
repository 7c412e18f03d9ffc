"""The frames module on known poses: MAVLink NED/FRD against the paper's NWU/FLU."""

import math

import pytest

from mavshared import frames as fr


def close(a, b, tol=1e-12):
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def test_vectors_flip_y_and_z():
    assert fr.ned_to_paper((1.0, 2.0, 3.0)) == (1.0, -2.0, -3.0)
    assert fr.paper_to_ned(fr.ned_to_paper((1.0, 2.0, 3.0))) == (1.0, 2.0, 3.0)


def test_gravity_reads_down_in_ned_and_up_in_paper_specific_force():
    # At rest and level the accelerometer reads -g on FRD z (pointing down),
    # i.e. +g on FLU z: specific force opposes gravity.
    assert fr.frd_to_flu((0.0, 0.0, -9.81)) == (0.0, 0.0, 9.81)


@pytest.mark.parametrize(
    "roll,pitch,yaw", [(0.1, 0.0, 0.0), (0.0, 0.2, 0.0), (0.0, 0.0, 0.7), (0.3, -0.2, 2.5)]
)
def test_rotation_conjugation_matches_euler_map(roll, pitch, yaw):
    q_ned = fr.euler_to_quat(roll, pitch, yaw)
    e_from_quat = fr.quat_to_euler(fr.quat_mav_to_paper(q_ned))
    assert close(e_from_quat, fr.euler_mav_to_paper(roll, pitch, yaw), 1e-12)


def test_known_poses_thrust_direction():
    # Nose-down pitch in NED (pitch < 0 is nose down? no: pitch > 0 is nose up in FRD/NED).
    # Pitch nose down by 10 deg in MAVLink terms is pitch = -10 deg; the paper's θ = +10 deg
    # and eq. (49) then accelerates the vehicle towards +x (north): forward flight.
    phi, theta, psi = fr.euler_mav_to_paper(0.0, math.radians(-10), 0.0)
    r = fr.euler_to_matrix(phi, theta, psi)
    thrust_dir = (r[0][2], r[1][2], r[2][2])
    assert thrust_dir[0] > 0.17 and abs(thrust_dir[1]) < 1e-12
    # Roll right (MAVLink roll > 0, right wing down) moves the vehicle east = paper -y.
    phi, theta, psi = fr.euler_mav_to_paper(math.radians(10), 0.0, 0.0)
    r = fr.euler_to_matrix(phi, theta, psi)
    assert r[1][2] < -0.17
    # Yaw 90 deg in NED (nose east) is ψ = -90 deg in NWU: body x points to paper -y.
    phi, theta, psi = fr.euler_mav_to_paper(0.0, 0.0, math.radians(90))
    r = fr.euler_to_matrix(phi, theta, psi)
    assert close((r[0][0], r[1][0], r[2][0]), (0.0, -1.0, 0.0), 1e-12)


def test_matrix_is_the_quaternion_rotation():
    e = (0.3, -0.4, 1.1)
    r = fr.euler_to_matrix(*e)
    w, x, y, z = fr.euler_to_quat(*e)
    rq = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    for a, b in zip(r, rq, strict=True):
        assert close(a, b, 1e-12)


def test_rates_round_trip_and_level_identity():
    rates = (0.3, -0.2, 0.5)
    body = fr.euler_rates_to_body_rates(0.2, -0.3, rates)
    assert close(fr.body_rates_to_euler_rates(0.2, -0.3, body), rates, 1e-12)
    assert close(fr.euler_rates_to_body_rates(0.0, 0.0, rates), rates, 0.0)


def test_wrap_pi():
    assert abs(fr.wrap_pi(3 * math.pi / 2) + math.pi / 2) < 1e-12
