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
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class KalmanNoise:
    """Noise densities (SI). Defaults suit the sim's documented sensor models."""

    acc: float = 2.0  # m/s^2 per sample: sensor noise plus attitude-error leakage
    acc_bias_walk: float = 0.02  # m/s^3 sqrt-density of the bias random walk
    baro: float = 0.5  # m, barometric altitude noise
    gps_pos_min: float = 0.3  # m, floor under the receiver's eph/epv
    gps_vel: float = 0.15  # m/s


class AxisKF:
    """``x = [p, v, b]``, ``ẍ = u − b`` with ``u`` the measured world acceleration."""

    __slots__ = ("p", "v", "b", "P00", "P01", "P02", "P11", "P12", "P22", "noise")

    def __init__(self, noise: KalmanNoise, p: float = 0.0, v: float = 0.0):
        self.noise = noise
        self.p, self.v, self.b = p, v, 0.0
        self.P00, self.P01, self.P02 = 25.0, 0.0, 0.0
        self.P11, self.P12, self.P22 = 4.0, 0.0, 0.04

    def predict(self, u: float, dt: float) -> None:
        """Propagate over ``dt`` with ``F = [[1, dt, -dt²/2], [0, 1, -dt], [0, 0, 1]]``."""
        d, h = dt, 0.5 * dt * dt
        a = u - self.b
        self.p += self.v * d + a * h
        self.v += a * d
        p00, p01, p02, p11, p12, p22 = self.P00, self.P01, self.P02, self.P11, self.P12, self.P22
        r00, r01, r02 = p00 + d * p01 - h * p02, p01 + d * p11 - h * p12, p02 + d * p12 - h * p22
        r11, r12 = p11 - d * p12, p12 - d * p22
        qa = self.noise.acc * self.noise.acc
        self.P00 = r00 + d * r01 - h * r02 + qa * h * h
        self.P01 = r01 - d * r02 + qa * h * d
        self.P02 = r02
        self.P11 = r11 - d * r12 + qa * d * d
        self.P12 = r12
        self.P22 = p22 + self.noise.acc_bias_walk**2 * d

    def update_position(self, z: float, var: float) -> None:
        """Scalar update with ``H = [1, 0, 0]``."""
        s = self.P00 + var
        k0, k1, k2 = self.P00 / s, self.P01 / s, self.P02 / s
        y = z - self.p
        self._correct(k0, k1, k2, y, self.P00, self.P01, self.P02)

    def update_velocity(self, z: float, var: float) -> None:
        """Scalar update with ``H = [0, 1, 0]``."""
        s = self.P11 + var
        k0, k1, k2 = self.P01 / s, self.P11 / s, self.P12 / s
        y = z - self.v
        self._correct(k0, k1, k2, y, self.P01, self.P11, self.P12)

    def _correct(self, k0: float, k1: float, k2: float, y: float,
                 h0: float, h1: float, h2: float) -> None:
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


class PositionFilter:
    """Three :class:`AxisKF` in the paper's world frame, plus a baro offset."""

    def __init__(self, noise: KalmanNoise | None = None):
        self.noise = noise or KalmanNoise()
        self.axes = (AxisKF(self.noise), AxisKF(self.noise), AxisKF(self.noise))
        self.initialised = False
        self.baro_offset: float | None = None  # baro datum minus GPS altitude
        self._baro_last: float | None = None
        self._offset_n = 0

    def reset(self, pos: tuple[float, float, float], vel: tuple[float, float, float]) -> None:
        """Start from a GPS fix."""
        for ax, p, v in zip(self.axes, pos, vel, strict=True):
            ax.p, ax.v, ax.b = p, v, 0.0
        self.initialised = True

    def predict(self, acc_world: tuple[float, float, float], dt: float) -> None:
        x, y, z = self.axes
        x.predict(acc_world[0], dt)
        y.predict(acc_world[1], dt)
        z.predict(acc_world[2], dt)

    def gps(self, pos: tuple[float, float, float], vel: tuple[float, float, float],
            eph: float, epv: float) -> None:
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

    def baro(self, altitude: float) -> None:
        """Barometric altitude (up, metres, any datum): corrects z once its offset is known."""
        self._baro_last = altitude
        if not self.initialised or self.baro_offset is None:
            return
        self.axes[2].update_position(altitude - self.baro_offset, self.noise.baro**2)

    def _track_baro_offset(self, gps_z: float) -> None:
        """Baro datum minus GPS altitude: a running mean over the first fixes, then a
        10 s (at 10 Hz) exponential average, so one bad fix cannot bias the height
        for good and slow baro drift is followed."""
        if self._baro_last is None:
            return
        d = self._baro_last - gps_z
        self._offset_n += 1
        if self.baro_offset is None:
            self.baro_offset = d
        else:
            self.baro_offset += max(1.0 / self._offset_n, 0.01) * (d - self.baro_offset)

    def position(self) -> tuple[float, float, float]:
        x, y, z = self.axes
        return (x.p, y.p, z.p)

    def velocity(self) -> tuple[float, float, float]:
        x, y, z = self.axes
        return (x.v, y.v, z.v)

    def bias(self) -> tuple[float, float, float]:
        x, y, z = self.axes
        return (x.b, y.b, z.b)
