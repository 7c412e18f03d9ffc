"""Gain changes in flight: a parameter set reaches the flying controller at the next step.

The controllers derive their per-channel coefficients in ``__init__`` from a
gains tree (fomav/control). A change is applied by building the controller
anew from the updated tree (validated by :func:`fomav.control.load_controller`)
and carrying its memories over, so a retune does not restart the integral
terms or the command filter:

* a controller with ``set_gains(tree)`` (the hook for user controllers) is
  retuned in place instead;
* otherwise the attributes named in :data:`MEMORY` move to the new object:
  fractional operators and filters only if their configuration (orders,
  ``λ``, ``T``, rates) is unchanged (a new order means a new memory kernel,
  which starts empty), plain state lists and counters always; the command
  filter keeps its state ``(x, v, u)`` with the new coefficients.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

from fomav.control import load_controller
from fomav.control.airframe import Airframe

# Memory attributes of the built-in controllers (sliding.py, foritsm.py, feng2014.py, pid.py).
MEMORY = ("_k", "sat", "mixer_sat", "_s_i", "_u1", "i_vel", "i_rate", "_ops", "_i_beta",
          "_i_rest", "_filter", "cmd_filter")
_CONFIG = ("order", "lam", "T", "dt", "channels", "t_max", "tol", "scheme")


def set_path(tree: dict[str, Any], dotted: str, value: float) -> None:
    """``tree["a"]["b"] = value`` for ``dotted = "a.b"`` (the path must exist)."""
    keys = dotted.split(".")
    node = tree
    for k in keys[:-1]:
        node = node[k]
    if keys[-1] not in node:
        raise KeyError(dotted)
    node[keys[-1]] = value


def _same_config(a: Any, b: Any, depth: int = 0) -> bool:
    """Same configuration attributes (recursively for nested operators, e.g. a bank's)."""
    if type(a) is not type(b):
        return False
    for name in _CONFIG:
        va, vb = getattr(a, name, None), getattr(b, name, None)
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            if not np.array_equal(np.asarray(va), np.asarray(vb)):
                return False
        elif va != vb:
            return False
    if depth < 2 and hasattr(a, "__dict__"):
        for k, v in vars(a).items():
            if _is_operator(v) and not _same_config(v, getattr(b, k, None), depth + 1):
                return False
    return True


def _is_operator(v: Any) -> bool:
    return callable(getattr(v, "reset", None)) and not isinstance(v, type)


def carry_memory(old: Any, new: Any) -> list[str]:
    """Move :data:`MEMORY` attributes from ``old`` to ``new``; returns the names that restart."""
    restarted = []
    for name in MEMORY:
        if not (hasattr(old, name) and hasattr(new, name)):
            continue
        a, b = getattr(old, name), getattr(new, name)
        if name == "cmd_filter":
            b.x, b.v, b.u = list(a.x), list(a.v), list(a.u)
        elif _is_operator(a):
            if _same_config(a, b):
                setattr(new, name, a)
            else:
                restarted.append(name)
        else:
            setattr(new, name, copy.copy(a))
    return restarted


class LiveGains:
    """Holds the flying controller's name and gains tree; :meth:`apply` retunes it."""

    def __init__(self, name: str, tree: Mapping[str, Any], airframe: Airframe, dt: float):
        self.name = name
        self.tree: dict[str, Any] = copy.deepcopy(dict(tree))
        self.af, self.dt = airframe, dt

    def apply(self, controller: Any, changes: Mapping[str, float]) -> tuple[Any, list[str]]:
        """Controller with ``changes`` (``"dotted.path" -> value``) applied, and restarts."""
        tree = copy.deepcopy(self.tree)
        for dotted, value in changes.items():
            set_path(tree, dotted, value)
        setter = getattr(controller, "set_gains", None)
        if callable(setter):
            setter(tree)
            self.tree = tree
            return controller, []
        new = load_controller(self.name, self.af, self.dt, gains=tree)
        restarted = carry_memory(controller, new)
        self.tree = tree
        return new, restarted
