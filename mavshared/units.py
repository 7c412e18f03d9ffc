"""Physical constants, the ISA atmosphere, and PX4's flat-earth map projection.

Both processes need the same atmosphere (the sim makes pressure from altitude,
the estimator turns it back) and the same map projection (the sim makes
lat/lon from NED, the estimator projects them back), so they live here once.
Plain floats; math only.
"""

from __future__ import annotations

import math

G0 = 9.80665  # standard gravity, m/s² (the unit behind MAVLink's "mG")
EARTH_RADIUS = 6371000.0  # m, PX4's CONSTANTS_RADIUS_OF_EARTH

# ISA troposphere (ICAO Doc 7488), valid to 11 km
ISA_P0 = 101325.0  # Pa at sea level
ISA_T0 = 288.15  # K at sea level
ISA_LAPSE = 0.0065  # K/m
ISA_R = 287.05287  # J/(kg K), specific gas constant of dry air
_ISA_EXP = G0 / (ISA_R * ISA_LAPSE)  # ≈ 5.25588


def isa_temperature(alt_m: float) -> float:
    """ISA temperature (K) at geopotential altitude ``alt_m`` above mean sea level."""
    return ISA_T0 - ISA_LAPSE * alt_m


def isa_pressure(alt_m: float) -> float:
    """ISA static pressure (Pa) at ``alt_m`` metres AMSL: ``p0 (1 - L h / T0)^(g0/(R L))``."""
    return ISA_P0 * (1.0 - ISA_LAPSE * alt_m / ISA_T0) ** _ISA_EXP


def isa_altitude(p_pa: float) -> float:
    """Pressure altitude (m) of a static pressure in Pa; the inverse of :func:`isa_pressure`."""
    return ISA_T0 / ISA_LAPSE * (1.0 - (p_pa / ISA_P0) ** (1.0 / _ISA_EXP))


class MapProjection:
    """Azimuthal equidistant projection around a reference, as PX4's ``MapProjection``.

    ``project(lat, lon) -> (north, east)`` in metres and ``reproject(north, east)
    -> (lat, lon)`` in degrees; exact inverses of each other (to float precision)
    and what PX4's estimator uses, so positions round-trip through HIL_GPS.
    """

    __slots__ = ("lat0", "lon0", "_lat0r", "_lon0r", "_sin0", "_cos0")

    def __init__(self, lat0_deg: float, lon0_deg: float) -> None:
        self.lat0 = lat0_deg
        self.lon0 = lon0_deg
        self._lat0r = math.radians(lat0_deg)
        self._lon0r = math.radians(lon0_deg)
        self._sin0 = math.sin(self._lat0r)
        self._cos0 = math.cos(self._lat0r)

    def project(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Latitude, longitude (deg) -> north, east (m) from the reference."""
        lat = math.radians(lat_deg)
        dlon = math.radians(lon_deg) - self._lon0r
        sin_lat, cos_lat = math.sin(lat), math.cos(lat)
        cos_dlon = math.cos(dlon)
        arg = self._sin0 * sin_lat + self._cos0 * cos_lat * cos_dlon
        c = math.acos(max(-1.0, min(1.0, arg)))
        k = c / math.sin(c) if c != 0.0 else 1.0
        north = k * (self._cos0 * sin_lat - self._sin0 * cos_lat * cos_dlon) * EARTH_RADIUS
        east = k * cos_lat * math.sin(dlon) * EARTH_RADIUS
        return north, east

    def reproject(self, north: float, east: float) -> tuple[float, float]:
        """North, east (m) from the reference -> latitude, longitude (deg)."""
        x = north / EARTH_RADIUS
        y = east / EARTH_RADIUS
        c = math.hypot(x, y)
        if c == 0.0:
            return self.lat0, self.lon0
        sin_c, cos_c = math.sin(c), math.cos(c)
        lat = math.asin(cos_c * self._sin0 + x * sin_c * self._cos0 / c)
        lon = self._lon0r + math.atan2(y * sin_c, c * self._cos0 * cos_c - x * self._sin0 * sin_c)
        return math.degrees(lat), math.degrees(lon)
