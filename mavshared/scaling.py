"""Every MAVLink unit scaling used on our links, in one place, both directions.

The MAVLink spec fixes integer units for many fields (``degE7``, ``mm``,
``cm/s``, ``mG``, ``cdeg``, ``hPa``...). Encoders round to the nearest integer
and clamp to the field's integer range, so an out-of-range value saturates
instead of making ``struct`` raise in the middle of a flight. Plain floats:
these run every sensor step (compiled with the per-step core, mavshared/compiled.py).
"""

from __future__ import annotations

import math

import cython

from mavshared.units import G0

if cython.compiled:
    from cython.cimports.libc.math import rint

INT16_MIN, INT16_MAX = -32768, 32767
UINT16_MAX = 65535
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

UNKNOWN_U16 = UINT16_MAX  # "unknown" for eph, epv, vel, cog in HIL_GPS
UNKNOWN_YAW = 0  # HIL_GPS.yaw: 0 = not available (36000 is north)

_G0 = cython.declare(cython.double, G0)
_RAD_TO_DEG = cython.declare(cython.double, 180.0 / math.pi)  # what math.degrees multiplies by


@cython.ccall
def clamp_int(x: cython.double, lo: cython.longlong, hi: cython.longlong) -> cython.longlong:
    """Round to nearest and saturate to ``[lo, hi]`` (NaN -> 0)."""
    if x != x:  # NaN
        return 0
    if x >= hi:
        return hi
    if x <= lo:
        return lo
    if cython.compiled:  # libm's rint: ties to even, as Python's round (without its call)
        return cython.cast(cython.longlong, rint(x))
    else:
        return round(x)


# --- angles and positions --------------------------------------------------------

@cython.ccall
def deg_to_degE7(deg: cython.double) -> cython.longlong:
    """Degrees -> degE7 (int32), e.g. latitude and longitude."""
    return clamp_int(deg * 1e7, INT32_MIN, INT32_MAX)


def degE7_to_deg(v: cython.double) -> float:
    return v * 1e-7


@cython.ccall
def m_to_mm(m: cython.double) -> cython.longlong:
    """Metres -> millimetres (int32), e.g. altitude MSL."""
    return clamp_int(m * 1000.0, INT32_MIN, INT32_MAX)


def mm_to_m(v: cython.double) -> float:
    return v * 1e-3


@cython.ccall
def rad_to_cdeg_heading(rad: cython.double) -> cython.longlong:
    """Heading in radians -> centidegrees in ``0..35999`` (uint16), e.g. HIL_GPS.cog."""
    return round(rad * _RAD_TO_DEG * 100.0) % 36000  # NaN and ±inf raise, as Python's round


def cdeg_to_rad(v: cython.double) -> float:
    return math.radians(v * 0.01)


@cython.ccall
def gps_yaw_cdeg(rad: cython.double) -> cython.longlong:
    """Yaw for HIL_GPS.yaw: ``1..36000`` centidegrees (36000 = north), 0 = unknown."""
    return rad_to_cdeg_heading(rad) or 36000


# --- velocities, accelerations ---------------------------------------------------

@cython.ccall
def mps_to_cmps_i16(v: cython.double) -> cython.longlong:
    """m/s -> cm/s in int16 (HIL_GPS vn/ve/vd, HIL_STATE_QUATERNION vx/vy/vz)."""
    return clamp_int(v * 100.0, INT16_MIN, INT16_MAX)


@cython.ccall
def mps_to_cmps_u16(v: cython.double) -> cython.longlong:
    """m/s -> cm/s in uint16 (HIL_GPS vel, airspeeds)."""
    return clamp_int(v * 100.0, 0, UINT16_MAX - 1)


def cmps_to_mps(v: cython.double) -> float:
    return v * 0.01


@cython.ccall
def mps2_to_mG(a: cython.double) -> cython.longlong:
    """m/s² -> milli-g (int16) with standard gravity (HIL_STATE_QUATERNION x/y/zacc)."""
    return clamp_int(a * 1000.0 / _G0, INT16_MIN, INT16_MAX)


def mG_to_mps2(v: cython.double) -> float:
    return v * _G0 / 1000.0


# --- GPS accuracy, pressure, temperature ----------------------------------------

@cython.ccall
def m_to_cm_u16(m: cython.double) -> cython.longlong:
    """Metres -> cm in uint16: HIL_GPS eph/epv, which PX4 reads as cm (docs/mavlink.md)."""
    return clamp_int(m * 100.0, 0, UINT16_MAX - 1)


@cython.ccall
def pa_to_hpa(p: cython.double) -> cython.double:
    """Pascal -> hectopascal (HIL_SENSOR abs_pressure, diff_pressure are float hPa)."""
    return p * 0.01


@cython.ccall
def hpa_to_pa(p: cython.double) -> cython.double:
    return p * 100.0


@cython.ccall
def kelvin_to_celsius(t: cython.double) -> cython.double:
    """HIL_SENSOR.temperature is °C (float)."""
    return t - 273.15
