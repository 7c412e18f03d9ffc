"""The parameter table: every controller gain, the commander's PX4-named settings, rates.

Controller gains are flattened from each built-in controller's gains tree
(``fomav/control/gains/NAME.yaml``) with bounds from its ``schema()``:

* FORITSM ``FOR_<AXIS>_<KEY>``, Feng 2014 ``FENG_<AXIS>_<KEY>`` (axes X, Y, Z,
  PHI, THE, PSI; keys K1 = κ1, K2 = κ2, MU = μ2, EPS = sig core, ALPHA = α,
  BETA = β, LAMBDA = Λ, LAM = λ, T, UPS_D = Υ_d, UPS_T = Υ_T, ZETA0 = ζ0,
  KF = K_f), and ``<P>_TILT_MAX``, ``<P>_THR_MIN``, ``<P>_THR_MAX``,
  ``<P>_CF_OMEGA``, ``<P>_CF_ZETA`` for limits and the command filter;
* the PID's gains already carry PX4's names (``MC_ROLLRATE_P``...), its limits
  are ``PID_TILT_MAX``...; a user controller's tree gets ``USR_...``.

Each gain's ``target`` is ``"<controller>:<dotted.key.path>"``; the flight
controller applies a change to the flying controller at the next step
(:mod:`fomav.params.live`). The other parameters use PX4's names and meaning
where PX4 has one (docs/gcs.md lists them with PX4's defaults).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fomav.params.store import INT32, REAL32, Param, ParamStore

AXIS_NAMES = {"x": "X", "y": "Y", "z": "Z", "phi": "PHI", "theta": "THE", "psi": "PSI"}
KEY_NAMES = {
    "kappa1": "K1", "kappa2": "K2", "mu": "MU", "sig_eps": "EPS", "alpha": "ALPHA",
    "beta": "BETA", "Lambda": "LAMBDA", "lam": "LAM", "T": "T", "Upsilon_d": "UPS_D",
    "Upsilon_T": "UPS_T", "zeta0": "ZETA0", "K_f": "KF", "tilt_max": "TILT_MAX",
    "thrust_min": "THR_MIN", "thrust_max": "THR_MAX", "command_filter": "CF",
    "omega": "OMEGA", "zeta": "ZETA",
}
PREFIXES = {"foritsm": "FOR", "feng2014": "FENG", "pid": "PID"}

# (name, default, kind, lo, hi, doc); PX4 names keep PX4's meaning (own defaults: small vehicle)
SYSTEM_PARAMS: tuple[tuple[str, float, int, float, float, str], ...] = (
    ("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.2, 100.0, "takeoff altitude (m) when NAV_TAKEOFF gives NaN"),
    ("MPC_TKO_SPEED", 1.0, REAL32, 0.1, 5.0, "takeoff climb speed (m/s)"),
    ("MPC_LAND_SPEED", 0.5, REAL32, 0.1, 3.0, "landing descent speed (m/s)"),
    ("MPC_XY_CRUISE", 1.0, REAL32, 0.1, 10.0, "horizontal speed of goto/mission/RTL legs (m/s)"),
    ("MPC_ACC_HOR", 1.0, REAL32, 0.1, 10.0, "acceleration of the smooth legs (m/s^2)"),
    ("NAV_ACC_RAD", 0.25, REAL32, 0.05, 50.0, "waypoint acceptance radius (m)"),
    ("RTL_RETURN_ALT", 5.0, REAL32, 0.5, 150.0, "RTL climbs to at least this altitude (m)"),
    ("MPC_THR_MIN", 0.12, REAL32, 0.05, 0.5,
     "minimum thrust (share of the maximum): the thrust with ground contact"),
    ("LNDMC_TRIG_TIME", 0.24, REAL32, 0.1, 10.0,
     "land detector: time of its three stages together (s), a third each"),
    ("LNDMC_Z_VEL_MAX", 0.25, REAL32, 0.0, 10.0, "land detector: max vertical speed (m/s)"),
    ("LNDMC_XY_VEL_MAX", 1.5, REAL32, 0.0, 10.0, "land detector: max horizontal speed (m/s)"),
    ("LNDMC_ROT_MAX", 20.0, REAL32, 0.0, 360.0,
     "land detector: max roll/pitch rate when maybe landed (deg/s)"),
    ("FMV_LND_GND_ACC", 1.0, REAL32, 0.0, 20.0,
     "land detector: upward acceleration beyond the thrust's that means ground contact "
     "(m/s^2, 0 = off)"),
    ("COM_DISARM_LAND", 2.0, REAL32, -1.0, 20.0, "auto-disarm this long after landing (s, <0 off)"),
    ("COM_DISARM_PRFLT", 10.0, REAL32, -1.0, 60.0,
     "auto-disarm if armed on the ground without takeoff (s, <0 off)"),
    ("COM_OF_LOSS_T", 1.0, REAL32, 0.1, 60.0, "offboard setpoint loss timeout -> hold (s)"),
    ("COM_DL_LOSS_T", 10, INT32, 1, 300, "GCS link loss timeout (s) for NAV_DLL_ACT"),
    ("NAV_DLL_ACT", 0, INT32, 0, 3, "GCS link loss action: 0 none, 1 hold, 2 RTL, 3 land"),
    ("EKF2_NOAID_TOUT", 5_000_000, INT32, 500_000, 10_000_000,
     "max inertial dead-reckoning time (us) before the horizontal position is invalid"),
    ("COM_POS_FS_DELAY", 1, INT32, 1, 100,
     "position lost this long (s) in a mode that needs it -> failsafe (Descend, no RC)"),
    ("COM_POSCTL_NAVL", 0, INT32, 0, 1,
     "position control navigation loss response: 0 altitude/manual, 1 land/descend "
     "(without RC both descend)"),
    ("COM_POS_FS_EPH", 5.0, REAL32, -1.0, 400.0,
     "horizontal position error (m) above which the position is invalid (-1 off)"),
    ("GF_ACTION", 2, INT32, 0, 5,
     "geofence breach action: 0 none, 1 warning, 2 hold, 3 RTL, 5 land (4 = land here)"),
    ("GF_MAX_HOR_DIST", 0.0, REAL32, 0.0, 10000.0,
     "geofence: max horizontal distance from home (m, 0 off)"),
    ("GF_MAX_VER_DIST", 0.0, REAL32, 0.0, 10000.0, "geofence: max altitude above home (m, 0 off)"),
    ("SYS_FAILURE_EN", 0, INT32, 0, 1,
     "failure injection (MAV_CMD_INJECT_FAILURE): 0 DENIED, 1 enabled (PX4)"),
    ("COM_RC_IN_MODE", 4, INT32, 0, 4, "no RC in SITL: 4 = stick input disabled (PX4)"),
    ("MAV_SYS_ID", 1, INT32, 1, 1, "system id (fixed)"),
    ("MAV_COMP_ID", 1, INT32, 1, 1, "component id (fixed)"),
    ("MAV_TYPE", 2, INT32, 2, 2, "MAV_TYPE_QUADROTOR (fixed)"),
    ("SYS_AUTOSTART", 10016, INT32, 10016, 10016, "PX4 SITL airframe id (fixed, for GCSs)"),
    ("FMV_NVF_RATE", 5.0, REAL32, 0.0, 50.0,
     "rate (Hz) of controller internals as NAMED_VALUE_FLOAT/DEBUG_VECT (0 off)"),
    ("FMV_GCS_MAXDG", 8, INT32, 1, 1000, "GCS/offboard datagrams processed per control step"),
    ("FMV_IDLE", 0.05, REAL32, 0.0, 0.3, "motor command while armed on the ground"),
    ("FMV_BAT_CAP", 1500.0, REAL32, 100.0, 20000.0, "simulated battery capacity (mAh)"),
)
READONLY = {"MAV_SYS_ID", "MAV_COMP_ID", "MAV_TYPE", "SYS_AUTOSTART", "FMV_CTRL_RATE"}


def gain_name(prefix: str, path: tuple[str, ...]) -> str:
    """``("axes", "x", "kappa1")`` -> ``FOR_X_K1``; top-level PX4 names stay as they are."""
    if prefix == "PID" and len(path) == 1:
        return path[0]
    parts = [AXIS_NAMES.get(k, KEY_NAMES.get(k, k.upper())) for k in path
             if k not in ("axes", "limits")]
    return "_".join([prefix, *parts])


def flatten(tree: Mapping[str, Any], schema: Mapping[str, Any] | None,
            path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], float, float, float]]:
    """Numeric leaves of a gains tree as ``(path, value, lo, hi)`` (bounds from ``schema``)."""
    out = []
    for key, value in tree.items():
        p = path + (str(key),)
        spec = schema.get(key) if isinstance(schema, Mapping) else None
        if isinstance(value, Mapping):
            out.extend(flatten(value, spec if isinstance(spec, Mapping) else None, p))
        elif isinstance(value, int | float) and not isinstance(value, bool):
            lo, hi = spec if isinstance(spec, tuple | list) else (-1e9, 1e9)
            out.append((p, float(value), float(lo), float(hi)))
    return out


def gain_params(controller: str, tree: Mapping[str, Any],
                schema: Mapping[str, Any] | None) -> list[Param]:
    """Parameters for one controller's gains; names over 16 characters are left out."""
    prefix = PREFIXES.get(controller, "USR")
    out = []
    for path, value, lo, hi in flatten(tree, schema):
        name = gain_name(prefix, path)
        if len(name) <= 16:
            out.append(Param(name, value, REAL32, lo, hi, f"{controller}:{'.'.join(path)}",
                             f"{controller} gain {'.'.join(path)}"))
    return out


def build_store(gain_trees: Mapping[str, tuple[Mapping[str, Any], Mapping[str, Any] | None]],
                control_rate: float) -> ParamStore:
    """The whole table: system parameters first, then each controller's gains.

    ``gain_trees`` maps controller name -> ``(gains tree, schema)``.
    """
    store = ParamStore()
    for name, default, kind, lo, hi, doc in SYSTEM_PARAMS:
        store.add(Param(name, default, kind, lo, hi, "", doc, name in READONLY))
    store.add(Param("FMV_CTRL_RATE", control_rate, REAL32, control_rate, control_rate, "",
                    "control rate (Hz), fixed by the sim link", True))
    for ctrl, (tree, schema) in gain_trees.items():
        for p in gain_params(ctrl, tree, schema):
            if p.name not in store:
                store.add(p)
    return store


def builtin_trees(active: str, active_tree: Mapping[str, Any]) -> dict[str, tuple[Any, Any]]:
    """Gains trees of every built-in controller (defaults) with the flying one's actual tree."""
    from fomav.control import BUILTIN, controller_class, resolve_gains

    out: dict[str, tuple[Any, Any]] = {}
    names = [active] + [n for n in BUILTIN if n != active]
    for n in names:
        cls = controller_class(n)
        schema_fn = getattr(cls, "schema", None)
        schema = schema_fn() if callable(schema_fn) else None
        tree = active_tree if n == active else resolve_gains(cls, None)
        out[n] = (tree, schema)
    return out
