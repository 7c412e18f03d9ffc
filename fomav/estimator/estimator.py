"""The flight controller's estimator: Mahony attitude + per-axis Kalman position.

Inputs are already in the paper's frames and SI units (the flight-controller
process converts HIL_SENSOR / HIL_GPS with :mod:`mavshared.frames`); this module
knows nothing of MAVLink. One :meth:`Estimator.sensor` call per sensor frame,
one :meth:`Estimator.gps` call per fix, then :meth:`Estimator.state`. Part of the
per-step core (mavshared.compiled).
"""

from __future__ import annotations

from collections.abc import Sequence

import cython

from fomav.control.base import VehicleState
from fomav.estimator.attitude import MahonyGains
from fomav.estimator.position import KalmanNoise

if cython.compiled:  # C-level calls into the filters and the state (attitude.pxd,
    # position.pxd, state.pxd); the interpreter imports the same
    from cython.cimports.fomav.estimator.attitude import MahonyFilter
    from cython.cimports.fomav.estimator.position import PositionFilter
    from cython.cimports.fomav.estimator.state import make_state, world_acc
else:
    from fomav.estimator.attitude import MahonyFilter
    from fomav.estimator.position import PositionFilter
    from fomav.estimator.state import make_state, world_acc

Vec3 = tuple[float, float, float]

# s without a GPS fix (10 Hz) after which the kinematic acceleration is unknown
GPS_STALE = 0.35


@cython.final
@cython.cclass
class Estimator:
    """Attitude, position, velocity and world acceleration from the sensor frames.

    ``kin_tau`` is the time constant (s) of the low-pass on the GPS-velocity
    derivative handed to the attitude filter as the kinematic acceleration.

    Without GPS (no fix for :data:`GPS_STALE` s after one was seen) that
    acceleration is unknown, and the accelerometer no longer says where "up" is
    while the vehicle manoeuvres: the attitude runs on the gyro alone (its bias
    already learned) until fixes return. Correcting the tilt with a stale
    kinematic acceleration was what made dead reckoning drift ~12 m in 5 s on
    the helix (docs/fc.md, "GPS loss").

    Its attributes are declared in estimator.pxd (C calls into the filters, attitude.pxd
    and position.pxd): ``t`` is the time of the last frame (or None), ``_gyro`` and
    ``_acc_world`` the last gyro sample and world acceleration (held while none comes),
    ``_gps_prev`` ``(t, vel)`` of the last fix (or None).
    """

    def __init__(self, g: float, gains: MahonyGains | None = None,
                 noise: KalmanNoise | None = None, declination: float = 0.0,
                 kin_tau: float = 0.05):
        self.g = g
        self.attitude = MahonyFilter(g, gains, declination)
        self.position = PositionFilter(noise)
        self.kin_tau = kin_tau
        self.t = None
        self._omega = (0.0, 0.0, 0.0)
        self._acc = (0.0, 0.0, 0.0)
        self._gps_prev = None
        self._a_kin = (0.0, 0.0, 0.0)
        self._gyro = (0.0, 0.0, 0.0)
        self._acc_world = (0.0, 0.0, 0.0)

    def start_in_flight(self, pos: Sequence[float], vel: Sequence[float],
                        rate_hz: float = 500.0) -> None:
        """A vehicle already in flight at ``pos``, ``vel``: position filter converged there
        (:meth:`PositionFilter.start_in_flight`); the attitude initialises from its first
        accelerometer and magnetometer sample as always (it converges within a step)."""
        self.position.start_in_flight(pos, vel, rate_hz)

    @property
    def ready(self) -> bool:
        """True once attitude and position are initialised (a GPS fix has arrived)."""
        return self.attitude.initialised and self.position.initialised

    @cython.ccall
    def sensor(self, t: float, gyro: Sequence[float] | None, f_body: Sequence[float] | None,
               mag: Sequence[float] | None, baro_alt: object, dt_nominal: float) -> None:
        """One sensor frame at time ``t``: attitude step, then Kalman prediction and baro.

        A sensor the frame does not update is None: the last gyro sample is held
        (nothing else knows the rotation), and without an accelerometer sample the
        attitude goes without its tilt correction and the prediction holds the
        last world acceleration (a held body specific force would turn with the
        vehicle). ``baro_alt``: a float, or None.
        """
        dt = dt_nominal if self.t is None else t - self.t
        if not 0.0 < dt < 1.0:
            dt = dt_nominal
        self.t = t
        if gyro is None:
            gyro = self._gyro
        self._gyro = tuple(gyro)
        tilt = f_body if not self.gps_lost(t) else None
        q = self.attitude.update(dt, gyro, tilt, mag)
        self._omega = self.attitude.rates(gyro)
        acc = world_acc(q, f_body, self.g) if f_body is not None else self._acc_world
        self._acc_world = acc
        b = self.position.bias()
        self._acc = (acc[0] - b[0], acc[1] - b[1], acc[2] - b[2])
        if self.position.initialised:
            self.position.predict(acc, dt)
        if baro_alt is not None:
            self.position.baro(baro_alt)

    @cython.ccall
    def gps_lost(self, t: cython.double) -> cython.bint:
        """A fix was seen, but none for :data:`GPS_STALE` seconds."""
        prev = self._gps_prev
        return prev is not None and t - prev[0] > GPS_STALE

    def gps(self, t: float, pos: Sequence[float], vel: Sequence[float], eph: float,
            epv: float) -> None:
        """One GPS fix (paper world frame, 1-σ accuracies in metres)."""
        self.position.gps(pos, vel, eph, epv)
        prev = self._gps_prev
        self._gps_prev = (t, vel)
        if prev is None or not 0.0 < t - prev[0] < 1.0:
            return
        dt = t - prev[0]
        k = dt / (self.kin_tau + dt)
        ak = self._a_kin
        self._a_kin = tuple(
            a + k * ((v - vp) / dt - a) for a, v, vp in zip(ak, vel, prev[1], strict=True)
        )
        self.attitude.set_kinematic_acc(self._a_kin)

    @cython.ccall
    def state(self) -> VehicleState:
        """The current estimate as the controller's state."""
        return make_state(self.t or 0.0, self.attitude.q, self.position.position(),
                          self.position.velocity(), self._omega, self._acc)
