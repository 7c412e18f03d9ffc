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

Plain Python beside the compiled estimator: a few comparisons per step, on
values the flight controller already has (:class:`fomav.fc.sources.EstimatedSource`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from fomav.estimator.estimator import GPS_STALE

GPS_SEEN_US = 1_000_000  # µs: HIL_GPS older than this: no GPS (GPS_RAW_INT stops)
GPS_STALE_US = GPS_STALE * 1e6


@dataclass(slots=True)
class NavStatus:
    """The estimate's validity at one step (what ESTIMATOR_STATUS and the commander read)."""

    xy_valid: bool = True  # horizontal position and velocity (EKF2's xy_valid, v_xy_valid)
    gps_fused: bool = True  # a fix fused within GPS_STALE (EKF2's cs_gps)
    gps_fix: int | None = 3  # fix_type of the last HIL_GPS within GPS_SEEN_US; None: no GPS
    eph: float = 0.0  # m, 1-sigma horizontal position accuracy
    epv: float = 0.0  # m, 1-sigma vertical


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


def update_nav(out: NavStatus, ready: bool, position: Any, fix_usec: int | None,
               gps_usec: int | None, gps_fix: int, now_usec: int, noaid_us: int) -> NavStatus:
    """:func:`nav_status` written into ``out``, which it returns: the flight controller
    keeps one for its run (building a dataclass every step cost more than the check)."""
    fused_age = math.inf if fix_usec is None else now_usec - fix_usec
    x, y, z = position.axes
    out.xy_valid = ready and fused_age <= noaid_us
    out.gps_fused = fused_age <= GPS_STALE_US
    out.gps_fix = gps_fix if gps_usec is not None and now_usec - gps_usec <= GPS_SEEN_US \
        else None
    h, v = x.P00 + y.P00, z.P00
    # max(h, 0.0), spelled out: the builtin cost ~0.5 µs a call
    out.eph = math.sqrt(0.0 if h < 0.0 else h)
    out.epv = math.sqrt(0.0 if v < 0.0 else v)
    return out
