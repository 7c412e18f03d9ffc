"""Sensor models: the model's true state -> HIL_SENSOR, HIL_GPS, HIL_STATE_QUATERNION fields.

Frames on the wire are MAVLink's (world NED, body FRD): every conversion from
the model's NWU/FLU goes through :mod:`mavshared.frames`; every unit scaling
through :mod:`mavshared.scaling`; the atmosphere and the map projection through
:mod:`mavshared.units`, so the estimator inverts exactly what is done here.

Noise model, per axis (docs/sim.md, "Sensors"): ``y = x + b0 + b_k + σ n_k``
with ``n_k`` standard normal, ``b0`` a constant bias and ``b_k`` a random walk
``b_{k+1} = b_k + w √Δt n'_k`` (bias drift). Draws come from a numpy Generator
seeded with the scenario seed, in blocks (one numpy call per 1024 samples
instead of twenty per step), with separate streams for the IMU/baro and the GPS
so that changing one sensor's rate does not change the other's noise.

Compiled with the per-step core (mavshared/compiled.py): the snapshot, the
noise and the field tuples are typed C doubles; the same source runs as Python.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import cython
import numpy as np
from cython.cimports.libc.math import sqrt

from mavshared import frames, scaling, units
from sim.errors import SimConfigError

if cython.compiled:  # C-level calls (mavshared/*.pxd); the interpreter imports the same functions
    from cython.cimports.mavshared.frames import (
        euler_matrix9,
        euler_paper_to_mav,
        euler_to_quat,
        flip3,
        rotate_t,
    )
    from cython.cimports.mavshared.scaling import (
        deg_to_degE7,
        kelvin_to_celsius,
        m_to_mm,
        mps2_to_mG,
        mps_to_cmps_i16,
        mps_to_cmps_u16,
        pa_to_hpa,
        rad_to_cdeg_heading,
    )
    from cython.cimports.mavshared.units import isa_pressure, isa_temperature
    from cython.cimports.sim.model import Quadrotor
else:
    from mavshared.frames import (
        euler_matrix9,
        euler_paper_to_mav,
        euler_to_quat,
        flip3,
        rotate_t,
    )
    from mavshared.scaling import (
        deg_to_degE7,
        kelvin_to_celsius,
        m_to_mm,
        mps2_to_mG,
        mps_to_cmps_i16,
        mps_to_cmps_u16,
        pa_to_hpa,
        rad_to_cdeg_heading,
    )
    from mavshared.units import isa_pressure, isa_temperature
    from sim.model import Quadrotor

Vec3 = tuple[float, float, float]

# HIL_SENSOR.fields_updated bits (HIL_SENSOR_UPDATED_FLAGS)
ACCEL_BITS = 0b111
GYRO_BITS = 0b111 << 3
MAG_BITS = 0b111 << 6
ABS_PRESSURE_BIT = 1 << 9
DIFF_PRESSURE_BIT = 1 << 10
PRESSURE_ALT_BIT = 1 << 11
TEMPERATURE_BIT = 1 << 12
BARO_BITS = ABS_PRESSURE_BIT | DIFF_PRESSURE_BIT | PRESSURE_ALT_BIT | TEMPERATURE_BIT
ALL_BITS = ACCEL_BITS | GYRO_BITS | MAG_BITS | BARO_BITS  # 0x1FFF
_IMU = cython.declare(cython.long, ACCEL_BITS | GYRO_BITS)  # the same as C constants
_MAG = cython.declare(cython.long, MAG_BITS)
_BARO = cython.declare(cython.long, BARO_BITS)

# Earth field at PX4's default home (Zurich, 47.3977 N 8.5456 E), WMM2020 for
# 2024: declination ≈ +3.0°, inclination ≈ +63.6°, intensity ≈ 0.479 G. NED, gauss.
DEFAULT_EARTH_FIELD: Vec3 = (0.2126, 0.0111, 0.4291)

GPS_FIX_3D = 3
_BLOCK = 1024


@dataclass(frozen=True, slots=True)
class Noise:
    """One sensor's error model: white noise σ, constant bias, bias random-walk density."""

    noise: float = 0.0  # per-sample standard deviation, sensor unit
    bias: Vec3 = (0.0, 0.0, 0.0)  # constant, sensor unit, sensor axes FRD (baro: first value)
    bias_walk: float = 0.0  # sensor unit / √s


@dataclass(frozen=True, slots=True)
class GpsConfig:
    rate: float = 10.0  # Hz
    noise_h: float = 0.0  # m, per-sample σ, north and east
    noise_v: float = 0.0  # m, down
    vel_noise: float = 0.0  # m/s, each NED axis
    bias_walk: float = 0.0  # m/√s on position (slow wander), each axis
    eph: float = 0.3  # m, reported horizontal accuracy (cm on the wire, as PX4 reads it)
    epv: float = 0.4  # m, reported vertical accuracy
    satellites: int = 10
    fix_type: int = GPS_FIX_3D


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """The ``sensors:`` section of a scenario or vehicle file, validated."""

    gyro: Noise = Noise()  # rad/s
    accel: Noise = Noise()  # m/s²
    mag: Noise = Noise()  # gauss
    baro: Noise = Noise()  # m of pressure altitude
    gps: GpsConfig = GpsConfig()
    earth_field: Vec3 = DEFAULT_EARTH_FIELD  # NED, gauss
    mag_rate: float | None = None  # Hz; None = every sensor step
    baro_rate: float | None = None
    temperature_offset: float = 0.0  # K added to the ISA temperature

    def ideal(self) -> SensorConfig:
        """The same sensors without noise, bias or drift (``--ideal-sensors``)."""
        return replace(
            self, gyro=Noise(), accel=Noise(), mag=Noise(), baro=Noise(),
            gps=replace(self.gps, noise_h=0.0, noise_v=0.0, vel_noise=0.0, bias_walk=0.0),
        )


# Defaults when a file has no ``sensors:`` section: small, PX4-SITL-like errors.
DEFAULT_SENSORS = SensorConfig(
    gyro=Noise(noise=0.005, bias_walk=4e-5),
    accel=Noise(noise=0.05, bias_walk=6e-4),
    mag=Noise(noise=0.002),
    baro=Noise(noise=0.1, bias_walk=0.005),
    gps=GpsConfig(noise_h=0.1, noise_v=0.15, vel_noise=0.05),
)


@dataclass(frozen=True, slots=True)
class Home:
    """Where the world origin is: WGS-84 latitude, longitude (deg), altitude AMSL (m)."""

    lat: float = 47.397742
    lon: float = 8.545594
    alt: float = 488.0


@cython.final
@cython.cclass
class Snapshot:
    """The model's truth at one instant in MAVLink frames, computed once per sensor step.

    Every message of a step reads it, so the specific force and the body rates
    (which evaluate eq. 49) are computed once, not once per message.
    """

    n0: cython.double  # position about home (NED), m
    n1: cython.double
    n2: cython.double
    v0: cython.double
    v1: cython.double
    v2: cython.double
    e0: cython.double
    e1: cython.double
    e2: cython.double
    w0: cython.double
    w1: cython.double
    w2: cython.double
    f0: cython.double
    f1: cython.double
    f2: cython.double
    _quat: tuple  # quat, once asked for (the truth frames, after the sensors are out)

    @property
    def ned(self) -> tuple:
        """Position about home, NED, m."""
        return (self.n0, self.n1, self.n2)

    @property
    def vel(self) -> tuple:
        """NED velocity, m/s."""
        return (self.v0, self.v1, self.v2)

    @property
    def euler(self) -> tuple:
        """(φ, θ, ψ) of the paper, rad."""
        return (self.e0, self.e1, self.e2)

    @property
    def rates(self) -> tuple:
        """Body rates FRD, rad/s."""
        return (self.w0, self.w1, self.w2)

    @property
    def force(self) -> tuple:
        """Specific force FRD, m/s² (hover: -g z)."""
        return (self.f0, self.f1, self.f2)

    @property
    def quat(self) -> tuple:
        """Attitude NED/FRD ``(w, x, y, z)``."""
        if self._quat is None:
            roll, pitch, yaw = euler_paper_to_mav(self.e0, self.e1, self.e2)
            self._quat = euler_to_quat(roll, pitch, yaw)
        return self._quat


@cython.ccall
def snapshot(model: Any) -> Snapshot:
    """Read the model (paper frames NWU/FLU) into MAVLink frames via :mod:`mavshared.frames`.

    ``flip3`` is :func:`~mavshared.frames.flip_yz` (``paper_to_ned`` and ``flu_to_frd``).
    The simulator's :class:`~sim.model.Quadrotor` is read in place (compiled: its C
    doubles and C calls, sim/model.pxd); any other model through ``state``.
    """
    if isinstance(model, Quadrotor):
        quad: Quadrotor = model
        x: cython.double[::1] = quad.x
        return _snapshot(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8],
                         quad.body_rates(), quad.specific_force_body())
    s = model.state
    return _snapshot(s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], model.body_rates(),
                     model.specific_force_body())


@cython.cfunc
def _snapshot(x: cython.double, y: cython.double, z: cython.double, vx: cython.double,
              vy: cython.double, vz: cython.double, phi: cython.double, theta: cython.double,
              psi: cython.double, rates: tuple, force: tuple) -> Snapshot:
    """The :class:`Snapshot` of a model's position, velocity, attitude, body rates (FLU) and
    specific force (FLU)."""
    snap: Snapshot = Snapshot.__new__(Snapshot)
    r0: cython.double
    r1: cython.double
    r2: cython.double
    g0: cython.double
    g1: cython.double
    g2: cython.double
    r0, r1, r2 = rates
    g0, g1, g2 = force
    snap.n0, snap.n1, snap.n2 = flip3(x, y, z)
    snap.v0, snap.v1, snap.v2 = flip3(vx, vy, vz)
    snap.e0, snap.e1, snap.e2 = phi, theta, psi
    snap.w0, snap.w1, snap.w2 = flip3(r0, r1, r2)
    snap.f0, snap.f1, snap.f2 = flip3(g0, g1, g2)
    snap._quat = None
    return snap


# --- parsing the sensors section -------------------------------------------------------

_NOISE_KEYS = ("noise", "bias", "bias_walk", "rate")
_GPS_KEYS = tuple(f for f in GpsConfig.__dataclass_fields__)
_TOP_KEYS = ("gyro", "accel", "mag", "baro", "gps", "earth_field", "temperature_offset")


def _num(value: Any, where: str, lo: float = 0.0, lo_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SimConfigError(f"{where}: must be a finite number, got {value!r}")
    if value < lo or (lo_open and value == lo):
        raise SimConfigError(f"{where}: must be {'>' if lo_open else '>='} {lo:g}, got {value!r}")
    return float(value)


def _vec3(value: Any, where: str, scalar_ok: bool) -> Vec3:
    if scalar_ok and isinstance(value, int | float) and not isinstance(value, bool):
        v = _num(value, where, -math.inf)
        return (v, v, v)
    if not isinstance(value, list) or len(value) != 3:
        expected = "a number or a list of 3 numbers" if scalar_ok else "a list of 3 numbers"
        raise SimConfigError(f"{where}: must be {expected}, got {value!r}")
    x, y, z = (_num(v, f"{where}[{i}]", -math.inf) for i, v in enumerate(value))
    return (x, y, z)


def checked_mapping(value: Any, where: str, keys: tuple[str, ...]) -> Mapping[str, Any]:
    """``value`` as a mapping with only ``keys`` (None: empty); else a one-line error."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SimConfigError(f"{where}: must be a mapping with keys {', '.join(keys)}")
    unknown = sorted(set(value) - set(keys))
    if unknown:
        raise SimConfigError(f"{where}.{unknown[0]}: unknown key (expected one of "
                             f"{', '.join(keys)})")
    return value


def _noise(value: Any, where: str, default: Noise) -> tuple[Noise, float | None]:
    spec = checked_mapping(value, where, _NOISE_KEYS)
    noise = Noise(
        noise=_num(spec.get("noise", default.noise), f"{where}.noise"),
        bias=_vec3(spec["bias"], f"{where}.bias", True) if "bias" in spec else default.bias,
        bias_walk=_num(spec.get("bias_walk", default.bias_walk), f"{where}.bias_walk"),
    )
    rate = spec.get("rate")
    return noise, None if rate is None else _num(rate, f"{where}.rate", 0.0, lo_open=True)


def parse_sensors(value: Any, source: str, path: str = "sensors",
                  default: SensorConfig = DEFAULT_SENSORS) -> SensorConfig:
    """Validate a ``sensors:`` mapping (``None`` = defaults); errors name file and key path."""
    where = f"{source}: {path}"
    spec = checked_mapping(value, where, _TOP_KEYS)
    gyro, gyro_rate = _noise(spec.get("gyro"), f"{where}.gyro", default.gyro)
    accel, accel_rate = _noise(spec.get("accel"), f"{where}.accel", default.accel)
    for name, rate in (("gyro", gyro_rate), ("accel", accel_rate)):
        if rate is not None:
            raise SimConfigError(f"{where}.{name}.rate: the IMU runs at the sensor rate "
                                 "(--rate); remove this key")
    mag, mag_rate = _noise(spec.get("mag"), f"{where}.mag", default.mag)
    baro, baro_rate = _noise(spec.get("baro"), f"{where}.baro", default.baro)
    g = checked_mapping(spec.get("gps"), f"{where}.gps", _GPS_KEYS)
    d = default.gps
    sats = g.get("satellites", d.satellites)
    fix = g.get("fix_type", d.fix_type)
    for key, v, hi in (("satellites", sats, 255), ("fix_type", fix, 8)):
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= hi:
            raise SimConfigError(f"{where}.gps.{key}: must be an integer 0..{hi}, got {v!r}")
    gps = GpsConfig(
        rate=_num(g.get("rate", d.rate), f"{where}.gps.rate", 0.0, lo_open=True),
        noise_h=_num(g.get("noise_h", d.noise_h), f"{where}.gps.noise_h"),
        noise_v=_num(g.get("noise_v", d.noise_v), f"{where}.gps.noise_v"),
        vel_noise=_num(g.get("vel_noise", d.vel_noise), f"{where}.gps.vel_noise"),
        bias_walk=_num(g.get("bias_walk", d.bias_walk), f"{where}.gps.bias_walk"),
        eph=_num(g.get("eph", d.eph), f"{where}.gps.eph"),
        epv=_num(g.get("epv", d.epv), f"{where}.gps.epv"),
        satellites=sats,
        fix_type=fix,
    )
    field_ = (_vec3(spec["earth_field"], f"{where}.earth_field", False)
              if "earth_field" in spec else default.earth_field)
    return SensorConfig(
        gyro=gyro, accel=accel, mag=mag, baro=baro, gps=gps, earth_field=field_,
        mag_rate=mag_rate if "mag" in spec else default.mag_rate,
        baro_rate=baro_rate if "baro" in spec else default.baro_rate,
        temperature_offset=_num(spec.get("temperature_offset", default.temperature_offset),
                                f"{where}.temperature_offset", -math.inf),
    )


# --- noise streams -----------------------------------------------------------------------

@cython.final
@cython.cclass
class _Normals:
    """Standard normals drawn ``width`` at a time from a seeded Generator, in blocks.

    :meth:`advance` moves to the next row of ``width`` normals, :meth:`at` reads
    one of them. Compiled, a block stays the Generator's float64 bytes and is read
    in place; as Python it is a list of rows (``tolist``). The same numbers.
    """

    _rng: object
    _width: cython.Py_ssize_t
    _n: cython.Py_ssize_t  # rows in the block
    _i: cython.Py_ssize_t  # the current row
    _rows: list  # the block as Python floats (interpreter)
    _blk: bytes  # the block as float64 bytes (compiled)

    def __init__(self, rng: np.random.Generator, width: int) -> None:
        self._rng = rng
        self._width = width
        self._n = 0
        self._i = -1
        self._rows = []
        self._blk = b""

    @cython.ccall
    def advance(self) -> None:
        """Move to the next row (the first call: to the first row)."""
        self._i += 1
        if self._i >= self._n:
            block = self._rng.standard_normal((_BLOCK, self._width))
            if cython.compiled:
                self._blk = block.tobytes()
            else:
                self._rows = block.tolist()
            self._n = _BLOCK
            self._i = 0

    @cython.ccall
    def at(self, j: cython.Py_ssize_t) -> cython.double:
        """Normal ``j`` of the current row."""
        if cython.compiled:
            p: cython.p_const_char = self._blk
            return cython.cast(cython.p_const_double, p)[self._i * self._width + j]
        else:
            return self._rows[self._i][j]


@cython.final
@cython.cclass
class _Channel:
    """Bias state of one 3-axis sensor."""

    _b0: cython.double  # constant bias
    _b1: cython.double
    _b2: cython.double
    _w0: cython.double  # drift (random walk)
    _w1: cython.double
    _w2: cython.double
    _noise: cython.double
    _k: cython.double  # drift step per normal: w √Δt
    _walks: cython.bint

    def __init__(self, spec: Noise, dt: float) -> None:
        self._b0, self._b1, self._b2 = spec.bias
        self._w0 = self._w1 = self._w2 = 0.0
        self._noise = spec.noise
        self._k = spec.bias_walk * math.sqrt(dt)  # drift step per √Δt, computed once
        self._walks = bool(spec.bias_walk)

    @cython.ccall
    def apply(self, x0: cython.double, x1: cython.double, x2: cython.double, n: _Normals,
              j: cython.Py_ssize_t) -> tuple[cython.double, cython.double, cython.double]:
        """Add bias, drift and noise using normals ``j..j+5`` of ``n``; advance the drift."""
        s: cython.double = self._noise
        o0: cython.double = x0 + self._b0 + self._w0 + s * n.at(j)
        o1: cython.double = x1 + self._b1 + self._w1 + s * n.at(j + 1)
        o2: cython.double = x2 + self._b2 + self._w2 + s * n.at(j + 2)
        if self._walks:
            k: cython.double = self._k
            self._w0 += k * n.at(j + 3)
            self._w1 += k * n.at(j + 4)
            self._w2 += k * n.at(j + 5)
        return o0, o1, o2


# --- the sensor suite ----------------------------------------------------------------------

@cython.final
@cython.cclass
class Sensors:
    """Makes the sim link's sensor and truth messages from the model's state.

    ``rate`` is the sensor (control) rate in Hz; each ``*_fields`` method
    returns the positional arguments of the codec's encoder method, in
    pymavlink's order, ``time_usec`` first.
    """

    cfg = cython.declare(object, visibility="public")
    home = cython.declare(object, visibility="public")
    rate = cython.declare(object, visibility="public")
    g = cython.declare(object, visibility="public")
    proj = cython.declare(object, visibility="public")
    _imu_n: _Normals
    _gps_n: _Normals
    _gyro: _Channel
    _accel: _Channel
    _mag: _Channel
    _dt: cython.double
    _mag_every: cython.long
    _baro_every: cython.long
    _home_alt: cython.double
    _baro_b0: cython.double  # baro: constant bias, drift, noise, drift step, walks
    _baro_walk: cython.double
    _baro_noise: cython.double
    _baro_k: cython.double
    _baro_walks: cython.bint
    _temp_offset: cython.double
    _gps_noise_h: cython.double  # GPS: noise, drift and its step
    _gps_noise_v: cython.double
    _gps_vel_noise: cython.double
    _gps_k: cython.double
    _gps_walks: cython.bint
    _gw0: cython.double
    _gw1: cython.double
    _gw2: cython.double
    _gps_const: tuple  # fix type, eph, epv (cm), satellites
    _m0: cython.double  # the last magnetometer sample (held between its updates)
    _m1: cython.double
    _m2: cython.double
    _last_baro: tuple  # abs hPa, diff hPa, alt m, temp °C
    _field_paper: tuple

    def __init__(self, cfg: SensorConfig, home: Home, rate: float, seed: int, g: float) -> None:
        self.cfg = cfg
        self.home = home
        self.rate = rate
        self.g = g
        self.proj = units.MapProjection(home.lat, home.lon)
        dt = 1.0 / rate
        imu_seq, gps_seq = np.random.SeedSequence(seed).spawn(2)
        self._imu_n = _Normals(np.random.default_rng(imu_seq), 20)
        self._gps_n = _Normals(np.random.default_rng(gps_seq), 9)
        self._gyro = _Channel(cfg.gyro, dt)
        self._accel = _Channel(cfg.accel, dt)
        self._mag = _Channel(cfg.mag, dt)
        self._dt = dt
        self._mag_every = self._every(cfg.mag_rate)
        self._baro_every = self._every(cfg.baro_rate)
        self._home_alt = home.alt
        b = cfg.baro
        self._baro_b0, self._baro_walk, self._baro_noise = b.bias[0], 0.0, b.noise
        self._baro_k = b.bias_walk * math.sqrt(self._dt * self._baro_every)
        self._baro_walks = bool(b.bias_walk)
        self._temp_offset = cfg.temperature_offset
        gps = cfg.gps
        self._gps_noise_h, self._gps_noise_v = gps.noise_h, gps.noise_v
        self._gps_vel_noise = gps.vel_noise
        self._gps_walks = bool(gps.bias_walk)
        self._gps_k = gps.bias_walk * math.sqrt(1.0 / gps.rate) if self._gps_walks else 0.0
        self._gw0 = self._gw1 = self._gw2 = 0.0
        self._gps_const = (gps.fix_type, scaling.m_to_cm_u16(gps.eph),
                           scaling.m_to_cm_u16(gps.epv), gps.satellites)
        self._m0 = self._m1 = self._m2 = 0.0
        self._last_baro = (0.0, 0.0, 0.0, 0.0)
        self._field_paper = frames.ned_to_paper(cfg.earth_field)  # constant: converted once

    def _every(self, hz: float | None) -> int:
        """Sensor steps between updates of a slower sensor (1 = every step)."""
        if hz is None or hz >= self.rate:
            return 1
        return max(1, round(self.rate / hz))

    # --- HIL_SENSOR ----------------------------------------------------------

    @cython.ccall
    def hil_sensor_fields(self, k: cython.longlong, time_usec: object, snap: Snapshot) -> tuple:
        """HIL_SENSOR at sensor step ``k``: accel = specific force FRD (≈ (0, 0, −g) at hover)."""
        n: _Normals = self._imu_n
        n.advance()
        a0, a1, a2 = self._accel.apply(snap.f0, snap.f1, snap.f2, n, 0)
        g0, g1, g2 = self._gyro.apply(snap.w0, snap.w1, snap.w2, n, 6)
        bits: cython.long = _IMU
        if k % self._mag_every == 0:
            b0, b1, b2 = self._true_mag(snap)
            self._m0, self._m1, self._m2 = self._mag.apply(b0, b1, b2, n, 12)
            bits |= _MAG
        if k % self._baro_every == 0:
            self._last_baro = self._baro(-snap.n2, n.at(18), n.at(19))
            bits |= _BARO
        abs_p, diff_p, p_alt, temp = self._last_baro
        return (time_usec, a0, a1, a2, g0, g1, g2, self._m0, self._m1, self._m2,
                abs_p, diff_p, p_alt, temp, bits, 0)

    @cython.cfunc
    def _true_mag(self, snap: Snapshot) -> tuple[cython.double, cython.double, cython.double]:
        """Earth field in body FRD: ``C Rᵀ C B_ned`` via the paper-frame rotation (the
        rows of euler_to_matrix, Rᵀ v as world_to_body computes it)."""
        r: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                 cython.double, cython.double, cython.double, cython.double] = \
            euler_matrix9(snap.e0, snap.e1, snap.e2)
        fp: tuple = self._field_paper
        b0: cython.double
        b1: cython.double
        b2: cython.double
        b0, b1, b2 = fp
        x: cython.double
        y: cython.double
        z: cython.double
        x, y, z = rotate_t(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], b0, b1, b2)
        return flip3(x, y, z)  # FLU -> FRD

    @cython.cfunc
    def _baro(self, z: cython.double, n0: cython.double, n1: cython.double) -> tuple:
        """(abs hPa, diff hPa, pressure altitude m, temperature °C) from the model's height."""
        alt_true: cython.double = self._home_alt + z
        alt: cython.double = alt_true + self._baro_b0 + self._baro_walk + self._baro_noise * n0
        if self._baro_walks:
            self._baro_walk += self._baro_k * n1
        temp: cython.double = kelvin_to_celsius(isa_temperature(alt_true) + self._temp_offset)
        return pa_to_hpa(isa_pressure(alt)), 0.0, alt, temp

    # --- HIL_GPS ---------------------------------------------------------------

    @cython.ccall
    def hil_gps_fields(self, time_usec: object, snap: Snapshot) -> tuple:
        """HIL_GPS: lat/lon degE7, alt mm AMSL, NED velocity cm/s, ground speed, course."""
        n: _Normals = self._gps_n
        n.advance()
        north: cython.double = snap.n0 + self._gw0 + self._gps_noise_h * n.at(0)
        east: cython.double = snap.n1 + self._gw1 + self._gps_noise_h * n.at(1)
        down: cython.double = snap.n2 + self._gw2 + self._gps_noise_v * n.at(2)
        if self._gps_walks:
            k: cython.double = self._gps_k
            self._gw0 += k * n.at(3)
            self._gw1 += k * n.at(4)
            self._gw2 += k * n.at(5)
        vn: cython.double = snap.v0 + self._gps_vel_noise * n.at(6)
        ve: cython.double = snap.v1 + self._gps_vel_noise * n.at(7)
        vd: cython.double = snap.v2 + self._gps_vel_noise * n.at(8)
        lat, lon = self.proj.reproject(north, east)
        fix, eph, epv, sats = self._gps_const
        return (
            time_usec, fix,
            deg_to_degE7(lat), deg_to_degE7(lon),
            m_to_mm(self._home_alt - down),
            eph, epv,
            mps_to_cmps_u16(math.hypot(vn, ve)),
            mps_to_cmps_i16(vn), mps_to_cmps_i16(ve), mps_to_cmps_i16(vd),
            rad_to_cdeg_heading(math.atan2(ve, vn)),
            sats, 0, scaling.UNKNOWN_YAW,
        )

    # --- HIL_STATE_QUATERNION (truth) -----------------------------------------------

    @cython.ccall
    @cython.cpow(True)  # libm's pow, as Python's float ** (Cython's default goes through complex)
    def truth_fields(self, time_usec: object, snap: Snapshot) -> tuple:
        """HIL_STATE_QUATERNION: attitude NED/FRD, FRD rates, lat/lon/alt, NED velocity
        (cm/s) and the specific force FRD (mG), exact up to the wire's integer units."""
        lat, lon = self.proj.reproject(snap.n0, snap.n1)
        speed = mps_to_cmps_u16(sqrt(snap.v0 ** 2 + snap.v1 ** 2 + snap.v2 ** 2))
        return (
            time_usec, snap.quat, snap.w0, snap.w1, snap.w2,
            deg_to_degE7(lat), deg_to_degE7(lon), m_to_mm(self._home_alt - snap.n2),
            mps_to_cmps_i16(snap.v0), mps_to_cmps_i16(snap.v1), mps_to_cmps_i16(snap.v2),
            speed, speed,
            mps2_to_mG(snap.f0), mps2_to_mG(snap.f1), mps2_to_mG(snap.f2),
        )

    @cython.ccall
    def odometry_fields(self, time_usec: object, snap: Snapshot) -> tuple:
        """ODOMETRY: the same truth in float fields (no degE7/mm/cm-s quantisation).

        Position and velocity in MAV_FRAME_LOCAL_NED about home (``child_frame_id``
        LOCAL_NED: the velocity is NED too), attitude NED/FRD, body rates FRD.
        ``fomav fc --truth`` flies on it so that a lockstep truth run matches the
        in-process loop to float32 precision (docs/sitl.md).
        """
        return (time_usec, _LOCAL_NED, _LOCAL_NED, snap.n0, snap.n1, snap.n2, snap.quat,
                snap.v0, snap.v1, snap.v2, snap.w0, snap.w1, snap.w2,
                _NAN_COV, _NAN_COV, 0, _ESTIMATOR_NAIVE, 100)


_LOCAL_NED = 1  # MAV_FRAME_LOCAL_NED
_ESTIMATOR_NAIVE = 1  # MAV_ESTIMATOR_TYPE_NAIVE
_NAN_COV = (math.nan,) + (0.0,) * 20  # "covariance unknown": NaN first element
