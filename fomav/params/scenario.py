"""A scenario's ``params:``: autopilot parameters set before the flight, checked against the
parameter table.

``params: {EKF2_NOAID_TOUT: 10000000, COM_POS_FS_DELAY: 2}`` sets what a ground
station could set with PARAM_SET, before the first control step (the FC logs each
one as a parameter change at t = 0). Each name must be in the table and each
value in its range; an error is one line naming file, line and key. Controller
gains are not taken here: they belong in ``controller.gains``, which the
in-process loop flies too (a gain set here would fly only through the pair).

The scenario schema checks the names it can know (the system parameters and the
built-in controllers' gains); a user controller's ``USR_`` gains are refused in
the flight controller, which builds their table, with the same line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from fomav.params.store import ParamStore

USER_PREFIX = "USR_"


def check_params(store: ParamStore, values: Mapping[str, Any],
                 fail: Callable[[str, str], Exception], skip_user: bool = False) -> None:
    """Raise ``fail(name, expected)`` for the first bad entry of ``values``."""
    for name, value in values.items():
        if skip_user and name.startswith(USER_PREFIX):
            continue
        p = store.get(name)
        if p is None:
            raise fail(name, "unknown parameter (docs/gcs.md, \"Parameters\", lists them)")
        if p.target:
            raise fail(name, "a controller gain: set it in controller.gains (the in-process "
                       "loop flies those too)")
        err = store.check(p, float(value))
        if err is not None:
            raise fail(name, err.removeprefix(f"{name}: "))


def apply_params(store: ParamStore, values: Mapping[str, Any],
                 fail: Callable[[str, str], Exception]) -> None:
    """Check ``values`` against ``store`` (its own table) and set them."""
    check_params(store, values, fail)
    for name, value in values.items():
        store.set(name, float(value))
