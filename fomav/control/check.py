"""What a controller gives the flight stack, checked: its interface and its commands.

A researcher's controller is any class loaded by import path, so the stack
cannot trust it the way it trusts the built-in ones. Three checks, each with
one line that names the class and what was expected (``fomav/control/base.py``
documents the contract):

* :func:`check_interface`, when the class is loaded: ``__init__(airframe,
  gains, dt)``, ``reset()`` and ``update(state, ref)`` take the arguments the
  stack passes (a :class:`~fomav.errors.UserError`, nothing flies);
* :func:`first_command_fault`, on the first command of a controller object
  (:meth:`fomav.control.stack.ControlStack.update`): a
  :class:`~fomav.control.base.Command` whose thrust is a finite number and
  whose torque and attitude target are 3 finite numbers, internals a dict;
* every later command, in the compiled stack: a ``Command`` with finite
  thrust, torques and attitude target (a type test and seven ``isfinite``);
  :func:`command_fault` then finds the field for the message.

A command that fails is a :class:`ControllerFault`: the run stops at that
step and fails (in process the loop keeps what was flown; the SITL flight
controller exits with :data:`fomav.errors.EXIT_CONTROLLER`), and no criterion
passes on it (:func:`fomav.scenario.metrics.check_criteria`).
"""

from __future__ import annotations

import inspect
import math
from numbers import Real
from typing import Any

from fomav.control.base import Command
from fomav.errors import UserError

CONTRACT = "fomav/control/base.py"
# What the stack calls, and with which arguments (besides self).
_CALLS = (("__init__", ("airframe", "gains", "dt")), ("reset", ()),
          ("update", ("state", "ref")))


class ControllerFault(Exception):
    """A command the stack cannot fly; ``str()`` is the one line, ``t`` and ``field`` its parts."""

    def __init__(self, message: str, t: float, field: str) -> None:
        super().__init__(message)
        self.t = t
        self.field = field


def class_name(obj: Any) -> str:
    """``module.Class`` of a controller object or class."""
    cls = obj if isinstance(obj, type) else type(obj)
    return f"{cls.__module__}.{cls.__qualname__}"


def check_interface(cls: type, spec: str) -> None:
    """``cls`` takes what the stack passes (:data:`_CALLS`); else a one-line UserError.

    Classes whose signatures cannot be read (compiled extension types) are
    left to fail, if at all, when called.
    """
    for method, args in _CALLS:
        fn = getattr(cls, method, None)
        try:
            sig = inspect.signature(cls if method == "__init__" else fn)
        except (TypeError, ValueError):
            continue
        if method != "__init__":  # the function as found on the class: self comes first
            params = list(sig.parameters.values())
            if not params or params[0].kind not in (params[0].POSITIONAL_ONLY,
                                                    params[0].POSITIONAL_OR_KEYWORD,
                                                    params[0].VAR_POSITIONAL):
                continue  # a staticmethod or similar: bind as it is
            if params[0].kind is not params[0].VAR_POSITIONAL:
                sig = sig.replace(parameters=params[1:])
        try:
            sig.bind(*args)
        except TypeError:
            expected = f"{method}(self{''.join(', ' + a for a in args)})"
            raise UserError(
                f"controller '{spec}': class {cls.__qualname__} must define {expected} "
                f"({CONTRACT}); its {method} takes {_shown(sig, method)}") from None


def _shown(sig: inspect.Signature, method: str) -> str:
    """``(self, a, b)``: the parameters as written, without the return annotation."""
    text = str(sig.replace(return_annotation=inspect.Signature.empty))
    return f"(self, {text[1:]}" if text != "()" else "(self)"


def first_command_fault(cmd: Any, controller: Any, t: float) -> ControllerFault | None:
    """The fault of a controller's first command (every part checked), or None."""
    if not isinstance(cmd, Command):
        return _fault(controller, t, "type", f"returned {_kind(cmd)}, expected a "
                      "fomav.control.base.Command(thrust, torque, ...)")
    if not _real(cmd.thrust):
        return _fault(controller, t, "thrust", f"thrust is {_kind(cmd.thrust)}, expected a "
                      "number (N)")
    for name in ("torque", "attitude_target"):
        value = getattr(cmd, name)
        if not _triple(value):
            return _fault(controller, t, name, f"{name} is {_short(value)}, expected a tuple "
                          "of 3 numbers")
    if not isinstance(cmd.internals, dict):
        return _fault(controller, t, "internals", f"internals is {_kind(cmd.internals)}, "
                      "expected a dict of name -> number")
    return _non_finite(cmd, controller, t)


def command_fault(cmd: Any, controller: Any, t: float) -> ControllerFault:
    """The fault of a command that failed the stack's per-step test (names the field)."""
    fault = first_command_fault(cmd, controller, t)
    return fault if fault is not None else _fault(controller, t, "command",
                                                  f"gave an unusable command {_short(cmd)}")


def _non_finite(cmd: Command, controller: Any, t: float) -> ControllerFault | None:
    if not math.isfinite(cmd.thrust):
        return _fault(controller, t, "thrust", f"gave a non-finite thrust ({cmd.thrust!r})")
    for name in ("torque", "attitude_target"):
        for i, v in enumerate(getattr(cmd, name)):
            if not math.isfinite(v):
                return _fault(controller, t, f"{name}[{i}]",
                              f"gave a non-finite {name}[{i}] ({v!r})")
    return None


def _fault(controller: Any, t: float, field: str, what: str) -> ControllerFault:
    return ControllerFault(f"controller {class_name(controller)} {what} at t = {t:.3f} s "
                           f"(field {field}; {CONTRACT})", t, field)


def _real(v: Any) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def _triple(v: Any) -> bool:
    try:
        return len(v) == 3 and all(_real(x) for x in v) and not isinstance(v, str | bytes)
    except TypeError:
        return False


def _kind(v: Any) -> str:
    return f"a {type(v).__name__} {_short(v)}" if v is not None else "None"


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."
