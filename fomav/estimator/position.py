"""Position and velocity: one small Kalman filter per world axis.

Each axis of the paper's world frame (NWU) carries the state ``[p, v, b]``
(position, velocity, accelerometer bias along that axis). The accelerometer's
specific force rotated to the world plus gravity drives the prediction; GPS
position and velocity (10 Hz) and, on z, the barometric altitude (every
sensor step, less its datum offset: a running mean of baro minus GPS altitude
over the fixes, so one bad first fix does not bias the height for good)
correct it.

Why per-axis and closed form: the three axes decouple once the acceleration
is expressed in the world frame, and a 3-state filter written out by hand is
~60 float operations per axis per step, against ~10x more for generic numpy
matrices of this size. The bias is kept in the world frame, which is exact
for a slowly yawing vehicle and a good approximation otherwise (a body-frame
bias turns with yaw; the filter tracks it with its random-walk noise).
Part of the per-step core (mavshared.compiled).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cython


@dataclass(slots=True)
class KalmanNoise:
    """Noise densities (SI). Defaults suit the sim's documented sensor models."""

    acc: float = 2.0  # m/s^2 per sample: sensor noise plus attitude-error leakage
    acc_bias_walk: float = 0.02  # m/s^3 sqrt-density of the bias random walk
    baro: float = 0.5  # m, barometric altitude noise
    gps_pos_min: float = 0.3  # m, floor under the receiver's eph/epv
    gps_vel: float = 0.15  # m/s


@cython.final
@cython.cclass
class AxisKF:
    """``x = [p, v, b]``, ``ẍ = u − b`` with ``u`` the measured world acceleration (its
    attributes, all public, are declared in position.pxd)."""

    def __init__(self, noise: KalmanNoise, p: float = 0.0, v: float = 0.0):
        self.noise = noise
        self.p, self.v, self.b = p, v, 0.0
        self.P00, self.P01, self.P02 = 25.0, 0.0, 0.0
        self.P11, self.P12, self.P22 = 4.0, 0.0, 0.04

    @cython.ccall
    def predict(self, u: cython.double, dt: cython.double) -> None:
        """Propagate over ``dt`` with ``F = [[1, dt, -dt²/2], [0, 1, -dt], [0, 0, 1]]``."""
        d: cython.double = dt
        h: cython.double = 0.5 * dt * dt
        a: cython.double = u - self.b
        self.p += self.v * d + a * h
        self.v += a * d
        p00: cython.double = self.P00
        p01: cython.double = self.P01
        p02: cython.double = self.P02
        p11: cython.double = self.P11
        p12: cython.double = self.P12
        p22: cython.double = self.P22
        r00: cython.double = p00 + d * p01 - h * p02
        r01: cython.double = p01 + d * p11 - h * p12
        r02: cython.double = p02 + d * p12 - h * p22
        r11: cython.double = p11 - d * p12
        r12: cython.double = p12 - d * p22
        noise = self.noise
        acc: cython.double = noise.acc
        walk: cython.double = noise.acc_bias_walk
        qa: cython.double = acc * acc
        self.P00 = r00 + d * r01 - h * r02 + qa * h * h
        self.P01 = r01 - d * r02 + qa * h * d
        self.P02 = r02
        self.P11 = r11 - d * r12 + qa * d * d
        self.P12 = r12
        self.P22 = p22 + walk**2 * d

    @cython.ccall
    def update_position(self, z: cython.double, var: cython.double) -> None:
        """Scalar update with ``H = [1, 0, 0]``."""
        s: cython.double = self.P00 + var
        self._correct(self.P00 / s, self.P01 / s, self.P02 / s, z - self.p, self.P00,
                      self.P01, self.P02)

    @cython.ccall
    def update_velocity(self, z: cython.double, var: cython.double) -> None:
        """Scalar update with ``H = [0, 1, 0]``."""
        s: cython.double = self.P11 + var
        self._correct(self.P01 / s, self.P11 / s, self.P12 / s, z - self.v, self.P01,
                      self.P11, self.P12)

    @cython.cfunc
    def _correct(self, k0: cython.double, k1: cython.double, k2: cython.double,
                 y: cython.double, h0: cython.double, h1: cython.double,
                 h2: cython.double) -> cython.void:
        """``x += K y``, ``P -= K (H P)`` where ``(h0, h1, h2) = H P``."""
        self.p += k0 * y
        self.v += k1 * y
        self.b += k2 * y
        self.P00 -= k0 * h0
        self.P01 -= k0 * h1
        self.P02 -= k0 * h2
        self.P11 -= k1 * h1
        self.P12 -= k1 * h2
        self.P22 -= k2 * h2


OFFSET_LEARNED = 100  # fixes after which the baro datum moves as a 1 % average
SEED_SAMPLES = 100  # baro samples (0.2 s at 500 Hz) that date the datum at an in-flight start
STEADY_SECONDS = 10.0  # of filter recursion for the in-flight covariance


def steady_covariance(noise: KalmanNoise, rate_hz: float = 500.0, gps_hz: float = 10.0
                      ) -> list[tuple[float, ...]]:
    """Per axis ``(P00, P01, P02, P11, P12, P22)`` after :data:`STEADY_SECONDS` of steady
    flight: the filter's own prediction at ``rate_hz``, fixes at ``gps_hz`` at the eph/epv
    floor, baro on z every step (the values do not enter a covariance, so zeros serve)."""
    dt = 1.0 / rate_hz
    every = max(1, round(rate_hz / gps_hz))
    var_p, var_v = noise.gps_pos_min**2, noise.gps_vel**2
    out = []
    for axis in range(3):
        ax = AxisKF(noise)
        for k in range(round(STEADY_SECONDS * rate_hz)):
            ax.predict(0.0, dt)
            if axis == 2:
                ax.update_position(0.0, noise.baro**2)
            if k % every == 0:
                ax.update_position(0.0, var_p)
                ax.update_velocity(0.0, var_v)
        out.append((ax.P00, ax.P01, ax.P02, ax.P11, ax.P12, ax.P22))
    return out


@cython.final
@cython.cclass
class PositionFilter:
    """Three :class:`AxisKF` in the paper's world frame, plus a baro offset.

    Its attributes are declared in position.pxd: ``baro_offset`` (public) is the baro
    datum minus the GPS altitude, ``_baro_last`` the last baro sample (or None),
    ``_seed_left`` the baro samples still dating the datum at an in-flight start.
    """

    def __init__(self, noise: KalmanNoise | None = None):
        self.noise = noise or KalmanNoise()
        self._x, self._y, self._z = AxisKF(self.noise), AxisKF(self.noise), AxisKF(self.noise)
        self.axes = (self._x, self._y, self._z)
        self.initialised = False
        self.baro_offset = None
        self._baro_last = None
        self._offset_n = 0
        self._seed_left = 0
        self._seed_k = 0

    def start_in_flight(self, pos: Sequence[float], vel: Sequence[float],
                        rate_hz: float = 500.0) -> None:
        """Start as the filter of a vehicle already in flight at ``pos``, ``vel``.

        Its covariance is the one its own recursion reaches in steady flight
        (:func:`steady_covariance`), and the baro datum is learned from the first
        :data:`SEED_SAMPLES` baro samples against the filter's own height (their
        mean: the height is known from the start), then moves as after
        :data:`OFFSET_LEARNED` fixes: the first GPS fix corrects the height as any
        fix in flight does, instead of defining it (docs/fc.md).
        """
        self.reset(pos, vel)
        for ax, cov in zip(self.axes, steady_covariance(self.noise, rate_hz), strict=True):
            a: AxisKF = ax
            a.P00, a.P01, a.P02, a.P11, a.P12, a.P22 = cov
        self._seed_left, self._seed_k = SEED_SAMPLES, 0

    def reset(self, pos: Sequence[float], vel: Sequence[float]) -> None:
        """Start from a GPS fix."""
        for ax, p, v in zip(self.axes, pos, vel, strict=True):
            ax.p, ax.v, ax.b = p, v, 0.0
        self.initialised = True

    @cython.ccall
    def predict(self, acc_world: Sequence[float], dt: cython.double) -> None:
        self._x.predict(acc_world[0], dt)
        self._y.predict(acc_world[1], dt)
        self._z.predict(acc_world[2], dt)

    def gps(self, pos: Sequence[float], vel: Sequence[float], eph: float, epv: float) -> None:
        """GPS fix in the paper's world frame; ``eph``/``epv`` are 1-σ metres."""
        if not self.initialised:
            self.reset(pos, vel)
        n = self.noise
        vh = max(eph, n.gps_pos_min) ** 2
        vv = max(epv, n.gps_pos_min) ** 2
        vvel = n.gps_vel**2
        for ax, p, v, var in zip(self.axes, pos, vel, (vh, vh, vv), strict=True):
            ax.update_position(p, var)
            ax.update_velocity(v, vvel)
        self._track_baro_offset(pos[2])

    @cython.ccall
    def baro(self, altitude: cython.double) -> None:
        """Barometric altitude (up, metres, any datum): corrects z once its offset is known."""
        self._baro_last = altitude
        if self._seed_left > 0:
            self._seed_baro(altitude)
            return
        if not self.initialised or self.baro_offset is None:
            return
        self._z.update_position(altitude - self.baro_offset, self.noise.baro**2)

    @cython.cfunc
    def _seed_baro(self, altitude: cython.double) -> cython.void:
        """One baro sample of the in-flight start's datum: the running mean of baro minus
        the filter's height (no baro correction until it is done)."""
        d: cython.double = altitude - self._z.p
        self._seed_k += 1
        self.baro_offset = d if self._seed_k == 1 else (
            self.baro_offset + (d - self.baro_offset) / self._seed_k)
        self._seed_left -= 1
        if self._seed_left == 0:
            self._offset_n = OFFSET_LEARNED

    def _track_baro_offset(self, gps_z: float) -> None:
        """Baro datum minus GPS altitude: a running mean over the first fixes, then a
        10 s (at 10 Hz) exponential average, so one bad fix cannot bias the height
        for good and slow baro drift is followed."""
        if self._baro_last is None or self._seed_left > 0:
            return
        d = self._baro_last - gps_z
        self._offset_n += 1
        if self.baro_offset is None:
            self.baro_offset = d
        else:
            self.baro_offset += max(1.0 / self._offset_n, 0.01) * (d - self.baro_offset)

    @cython.ccall
    def position(self) -> tuple:
        return (self._x.p, self._y.p, self._z.p)

    @cython.ccall
    def velocity(self) -> tuple:
        return (self._x.v, self._y.v, self._z.v)

    @cython.ccall
    def bias(self) -> tuple:
        return (self._x.b, self._y.b, self._z.b)
