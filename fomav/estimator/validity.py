"""Whether the estimate has a horizontal position, as PX4's EKF2 reports it.

EKF2 dead-reckons on the IMU when its aiding stops, and declares the horizontal
solution invalid ``EKF2_NOAID_TOUT`` (5 s) after the last fusion of a
measurement that bounds the velocity drift ("Maximum inertial dead-reckoning
time"); its ``eph`` / ``epv`` come from the covariance. fomav does the same with
its one aiding source, the GPS: :func:`nav_status` gives the horizontal
validity from the time of the last fix the estimator fused, and the accuracies
from the Kalman filter's position variances.

Both bounds apply, as in PX4: the time bound here (EKF2's), the covariance in
the commander (``COM_POS_FS_EPH``, :mod:`fomav.commander.position_loss`). With
PX4's defaults the time bound decides: dead reckoning from a settled hover, eph
grows 0.10 m -> 1.4 m in 5 s (on ``gps-loss-5s.yaml``'s helix the estimate is
1.1 m off by then), 4.8 m in 10 s, and reaches the 12.5 m of 2.5 x
``COM_POS_FS_EPH`` only after 16.4 s, past ``EKF2_NOAID_TOUT``'s 10 s maximum.
A time bound also does not trust the filter's model of its own drift, which
leaves out the attitude error leaking into the world acceleration (docs/fc.md,
"GPS loss").

Compiled with the per-step core (:mod:`mavshared.compiled`): a few comparisons per
step on values the flight controller already has
(:class:`fomav.fc.sources.EstimatedSource`), which as interpreted Python, with the
call, cost more than the check.
"""

from __future__ import annotations

import math
from typing import Any

import cython
from cython.cimports.libc.math import sqrt

from fomav.estimator.estimator import GPS_STALE

GPS_SEEN_US = 1_000_000  # µs: HIL_GPS older than this: no GPS (GPS_RAW_INT stops)
GPS_STALE_US = GPS_STALE * 1e6


@cython.final
@cython.cclass
class NavStatus:
    """The estimate's validity at one step (what ESTIMATOR_STATUS and the commander read)."""

    # horizontal position and velocity (EKF2's xy_valid, v_xy_valid)
    xy_valid = cython.declare(cython.bint, visibility="public")
    gps_fused = cython.declare(cython.bint, visibility="public")  # a fix fused within GPS_STALE
    # fix_type of the last HIL_GPS within GPS_SEEN_US; None: no GPS
    gps_fix = cython.declare(object, visibility="public")
    eph = cython.declare(cython.double, visibility="public")  # m, 1-sigma horizontal accuracy
    epv = cython.declare(cython.double, visibility="public")  # m, 1-sigma vertical

    @cython.annotation_typing(False)
    def __init__(self, xy_valid=True, gps_fused=True, gps_fix=3, eph=0.0, epv=0.0):
        self.xy_valid, self.gps_fused, self.gps_fix = xy_valid, gps_fused, gps_fix
        self.eph, self.epv = eph, epv

    def __repr__(self) -> str:
        return (f"NavStatus(xy_valid={self.xy_valid!r}, gps_fused={self.gps_fused!r}, "
                f"gps_fix={self.gps_fix!r}, eph={self.eph!r}, epv={self.epv!r})")


TRUTH = NavStatus()  # flying on ground truth: always valid


def nav_status(ready: bool, position: Any, fix_usec: int | None, gps_usec: int | None,
               gps_fix: int, now_usec: int, noaid_us: int) -> NavStatus:
    """The estimate's :class:`NavStatus` at ``now_usec``.

    ``position``: the estimator's :class:`~fomav.estimator.position.PositionFilter`;
    ``fix_usec``: time of the last fix it fused (None: none yet); ``gps_usec`` and
    ``gps_fix``: time and fix type of the last HIL_GPS; ``noaid_us``: ``EKF2_NOAID_TOUT``.
    """
    return update_nav(NavStatus(), ready, position, fix_usec, gps_usec, gps_fix, now_usec,
                      noaid_us)


@cython.ccall
def update_nav(out: NavStatus, ready: object, position: Any, fix_usec: object,
               gps_usec: object, gps_fix: object, now_usec: object,
               noaid_us: object) -> NavStatus:
    """:func:`nav_status` written into ``out``, which it returns: the flight controller
    keeps one for its run (building an object every step cost more than the check).

    The times are µs counts far below 2**53, exact as doubles: the comparisons give what
    Python's int comparisons give."""
    now: cython.double = now_usec
    fused_age: cython.double = math.inf if fix_usec is None else now - float(fix_usec)
    x, y, z = position.axes
    out.xy_valid = bool(ready) and fused_age <= float(noaid_us)
    out.gps_fused = fused_age <= GPS_STALE_US
    out.gps_fix = gps_fix if gps_usec is not None and now - float(gps_usec) <= GPS_SEEN_US \
        else None
    px: cython.double = x.P00
    py: cython.double = y.P00
    h: cython.double = px + py
    v: cython.double = z.P00
    # max(h, 0.0), spelled out: the builtin cost ~0.5 µs a call
    out.eph = sqrt(0.0 if h < 0.0 else h)
    out.epv = sqrt(0.0 if v < 0.0 else v)
    return out
