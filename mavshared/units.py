"""Physical constants, the ISA atmosphere, and PX4's flat-earth map projection.

Both processes need the same atmosphere (the sim makes pressure from altitude,
the estimator turns it back) and the same map projection (the sim makes
lat/lon from NED, the estimator projects them back), so they live here once.
Plain floats; math only (compiled with the per-step core, mavshared/compiled.py).
"""

from __future__ import annotations

import math

import cython
from cython.cimports.libc.math import acos, asin, atan2, cos, isinf, sin

G0 = 9.80665  # standard gravity, m/s² (the unit behind MAVLink's "mG")
EARTH_RADIUS = 6371000.0  # m, PX4's CONSTANTS_RADIUS_OF_EARTH

# ISA troposphere (ICAO Doc 7488), valid to 11 km
ISA_P0 = 101325.0  # Pa at sea level
ISA_T0 = 288.15  # K at sea level
ISA_LAPSE = 0.0065  # K/m
ISA_R = 287.05287  # J/(kg K), specific gas constant of dry air
_ISA_EXP = G0 / (ISA_R * ISA_LAPSE)  # ≈ 5.25588
# the same as C constants for the compiled functions
_P0 = cython.declare(cython.double, ISA_P0)
_T0 = cython.declare(cython.double, ISA_T0)
_L = cython.declare(cython.double, ISA_LAPSE)
_EXP = cython.declare(cython.double, _ISA_EXP)
_R_EARTH = cython.declare(cython.double, EARTH_RADIUS)
_RAD_TO_DEG = cython.declare(cython.double, 180.0 / math.pi)  # what math.degrees multiplies by
_DEG_TO_RAD = cython.declare(cython.double, math.pi / 180.0)  # and math.radians


@cython.ccall
def isa_temperature(alt_m: cython.double) -> cython.double:
    """ISA temperature (K) at geopotential altitude ``alt_m`` above mean sea level."""
    return _T0 - _L * alt_m


@cython.ccall
@cython.cpow(True)  # libm's pow, as Python's float ** (Cython's default goes through complex)
def isa_pressure(alt_m: cython.double) -> cython.double:
    """ISA static pressure (Pa) at ``alt_m`` metres AMSL: ``p0 (1 - L h / T0)^(g0/(R L))``."""
    return _P0 * (1.0 - _L * alt_m / _T0) ** _EXP


@cython.ccall
@cython.cpow(True)
def isa_altitude(p_pa: cython.double) -> cython.double:
    """Pressure altitude (m) of a static pressure in Pa; the inverse of :func:`isa_pressure`."""
    return _T0 / _L * (1.0 - (p_pa / _P0) ** (1.0 / _EXP))


@cython.final
@cython.cclass
class MapProjection:
    """Azimuthal equidistant projection around a reference, as PX4's ``MapProjection``.

    ``project(lat, lon) -> (north, east)`` in metres and ``reproject(north, east)
    -> (lat, lon)`` in degrees; exact inverses of each other (to float precision)
    and what PX4's estimator uses, so positions round-trip through HIL_GPS.
    """

    lat0 = cython.declare(object, visibility="readonly")  # as given
    lon0 = cython.declare(object, visibility="readonly")
    _lat0r: cython.double
    _lon0r: cython.double
    _sin0: cython.double
    _cos0: cython.double

    def __init__(self, lat0_deg: float, lon0_deg: float) -> None:
        self.lat0 = lat0_deg
        self.lon0 = lon0_deg
        self._lat0r = math.radians(lat0_deg)
        self._lon0r = math.radians(lon0_deg)
        self._sin0 = math.sin(self._lat0r)
        self._cos0 = math.cos(self._lat0r)

    @cython.ccall
    def project(self, lat_deg: cython.double,
                lon_deg: cython.double) -> tuple[cython.double, cython.double]:
        """Latitude, longitude (deg) -> north, east (m) from the reference."""
        lat: cython.double = lat_deg * _DEG_TO_RAD
        dlon: cython.double = lon_deg * _DEG_TO_RAD - self._lon0r
        _domain(lat, dlon)
        sin_lat: cython.double = sin(lat)
        cos_lat: cython.double = cos(lat)
        cos_dlon: cython.double = cos(dlon)
        arg: cython.double = self._sin0 * sin_lat + self._cos0 * cos_lat * cos_dlon
        c: cython.double = acos(max(-1.0, min(1.0, arg)))
        k: cython.double = c / sin(c) if c != 0.0 else 1.0
        north: cython.double = (k * (self._cos0 * sin_lat - self._sin0 * cos_lat * cos_dlon)
                                * _R_EARTH)
        east: cython.double = k * cos_lat * sin(dlon) * _R_EARTH
        return north, east

    @cython.ccall
    def reproject(self, north: cython.double, east: cython.double) -> tuple:
        """North, east (m) from the reference -> latitude, longitude (deg)."""
        x: cython.double = north / _R_EARTH
        y: cython.double = east / _R_EARTH
        c: cython.double = math.hypot(x, y)  # CPython's, not libm's (they may differ)
        if c == 0.0:
            return self.lat0, self.lon0
        _domain(c, 0.0)
        sin_c: cython.double = sin(c)
        cos_c: cython.double = cos(c)
        s: cython.double = cos_c * self._sin0 + x * sin_c * self._cos0 / c
        if s > 1.0 or s < -1.0:
            raise ValueError("math domain error")  # as math.asin (libm would return NaN)
        lat: cython.double = asin(s)
        lon: cython.double = self._lon0r + atan2(y * sin_c,
                                                 c * self._cos0 * cos_c - x * self._sin0 * sin_c)
        return lat * _RAD_TO_DEG, lon * _RAD_TO_DEG


@cython.cfunc
@cython.inline
def _domain(a: cython.double, b: cython.double) -> cython.void:
    """Raise as Python's ``math.sin`` does on an infinite angle (libm returns NaN)."""
    if isinf(a) or isinf(b):
        raise ValueError("math domain error")
