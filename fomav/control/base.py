"""The controller interface shared by FORITSM, Feng 2014, PID and user controllers.

A controller is a pure, stateful object with no I/O: :class:`VehicleState` and
:class:`Reference` in, :class:`Command` out, once per control step of a fixed
``dt``. The same object flies in process (tests, tuning) and inside the SITL
flight-controller process. A researcher plugs in their own by import path
``package.module:Class`` (see :func:`fomav.control.load_controller`).

:class:`Controller` is what every controller must have; :class:`ControllerBase`
declares the optional rest the flight stack uses (attitude target, actuator
feedback, deferred work, gains schema and tuning box) with its defaults, and
:func:`controller_hooks` / :func:`gains_schema` are the one place where the stack,
the ground station and the loader look them up, so a plain object with just
``reset`` and ``update`` flies as well as one that inherits the base class.

All quantities are in the paper's frames (world NWU z-up, body FLU, ZYX Euler
``φ, θ, ψ``; see :mod:`mavshared.frames`) and SI units.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

from fomav.control.airframe import Airframe

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(slots=True)
class VehicleState:
    """What the estimator knows, in the paper's frame.

    ``acc`` is the world-frame linear acceleration (the accelerometer's specific
    force rotated to the world plus gravity) and ``euler_acc`` an estimate of
    ``(φ̈, θ̈, ψ̈)`` (a filtered derivative of the gyro): FORITSM's sliding
    variables need the second derivative of the tracking error.
    """

    t: float
    pos: Vec3 = ZERO3
    vel: Vec3 = ZERO3
    acc: Vec3 = ZERO3
    euler: Vec3 = ZERO3
    euler_rate: Vec3 = ZERO3
    euler_acc: Vec3 = ZERO3
    omega_r: float = 0.0  # Ω_r, relative rotor speed (rad/s) of eq. (49)


@dataclass(slots=True)
class Reference:
    """Desired flat output: position with derivatives, and yaw with derivatives."""

    pos: Vec3 = ZERO3
    vel: Vec3 = ZERO3
    acc: Vec3 = ZERO3
    yaw: float = 0.0
    yaw_rate: float = 0.0
    yaw_acc: float = 0.0


@dataclass(slots=True)
class Command:
    """Controller output: collective thrust and body torques, plus what to log.

    ``attitude_target`` is the outer loop's ``(φ_d, θ_d, ψ_d)``; ``internals``
    holds named scalars (errors, sliding variables, control parts) for the log
    and the ground station; keep the names stable.
    """

    thrust: float
    torque: Vec3
    attitude_target: Vec3 = ZERO3
    internals: dict[str, float] = field(default_factory=dict)


@runtime_checkable
class Controller(Protocol):
    """What the flight stack calls. Construct with ``(airframe, gains, dt)``."""

    name: ClassVar[str]

    def __init__(self, airframe: Airframe, gains: Mapping[str, Any], dt: float) -> None: ...

    def reset(self) -> None:
        """Forget all history (fractional memories, integrators, filters)."""

    def update(self, state: VehicleState, ref: Reference) -> Command:
        """One control step at time ``state.t`` (steps are exactly ``dt`` apart)."""
        ...


class ControllerBase:
    """A base class for controllers: the whole contract, the optional parts as defaults.

    Inherit it to document what a controller supports (override what it does);
    the stack does not require it. Optional parts, and what the stack does
    without them:

    * ``attitude_target`` — offboard attitude ``(φ_d, θ_d, T)`` replacing the outer
      loop's output at the next :meth:`update` (``ψ_d`` stays ``ref.yaw``); ``None``
      is position control. A controller that honours it *defines* the attribute
      (``self.attitude_target = None`` in ``__init__``): it is declared here, not
      given a value, because its presence is the opt-in
      (:meth:`fomav.control.stack.ControlStack.set_attitude_target`, the ground
      hold's level target, the commander's SET_ATTITUDE_TARGET). Without it the
      vehicle cannot be flown in offboard attitude and the ground hold only resets.
    * :meth:`set_actuator_feedback` — the mixer's saturation report of the last step.
    * :meth:`finish_step` — work of this step that only the next step needs.
    * :meth:`schema` — the gains file's shape (``None``: gains are not checked).
    * :meth:`tunable` — the optimiser's search box (``{}``: nothing to tune).
    """

    name: ClassVar[str] = "controller"
    attitude_target: tuple[float, float, float] | None

    def __init__(self, airframe: Airframe, gains: Mapping[str, Any], dt: float) -> None:
        self.airframe, self.gains, self.dt = airframe, gains, dt

    def reset(self) -> None:
        """Forget all history (fractional memories, integrators, filters)."""

    def update(self, state: VehicleState, ref: Reference) -> Command:
        """One control step at time ``state.t`` (steps are exactly ``dt`` apart)."""
        raise NotImplementedError

    def set_actuator_feedback(self, directions: Sequence[int]) -> None:
        """After each step: per ``(T, τφ, τθ, τψ)`` the sign of (wanted − achieved) of the
        mixed command (+1 cut from above, −1 from below, 0 met), for anti-windup."""

    def finish_step(self) -> None:
        """Work of this step that only the next one needs (the SITL flight controller calls
        it once the actuator frame is out, while the simulator integrates). The next
        :meth:`update` must then give the same result whether or not it was called."""

    @classmethod
    def schema(cls) -> Mapping[str, Any] | None:
        """The gains tree's shape: nested mappings, leaves ``(lo, hi)`` closed ranges."""
        return None

    @classmethod
    def tunable(cls) -> dict[str, tuple[float, float]]:
        """``"a.b.c" -> (lo, hi)``: the gains an optimiser may move, and their box."""
        return {}


@dataclass(frozen=True, slots=True)
class ControllerHooks:
    """The optional parts of one controller object, looked up once (:func:`controller_hooks`)."""

    feedback: Callable[[Sequence[int]], None] | None
    finish_step: Callable[[], None] | None
    attitude_target: bool  # the controller honours ``attitude_target``
    # ``update_deferred`` and ``fill_internals`` (:func:`defers_internals`), or None
    update_deferred: Callable[[VehicleState, Reference], Command] | None = None
    fill_internals: Callable[[], None] | None = None


def controller_hooks(controller: Any) -> ControllerHooks:
    """What of :class:`ControllerBase`'s optional part ``controller`` has (any object)."""
    deferred = defers_internals(controller)
    return ControllerHooks(
        _callable(controller, "set_actuator_feedback"), _callable(controller, "finish_step"),
        hasattr(controller, "attitude_target"),
        controller.update_deferred if deferred else None,
        controller.fill_internals if deferred else None)


def defers_internals(controller: Any) -> bool:
    """Whether ``controller`` can leave its internals to after the actuator send.

    Such a controller's ``update_deferred(state, ref)`` is its ``update`` with the
    command's ``internals`` left empty; ``fill_internals()`` (after the send, or at
    the next step at the latest) fills that dict with what ``update`` would have put
    in it, in the same order. Only a class that says so itself
    (``DEFERS_INTERNALS = True`` in its own body, the built-in controllers): a
    subclass's overrides (``update``, ``_add_internals``) may read or write the
    internals during the step, so it does not inherit the promise.
    """
    return vars(type(controller)).get("DEFERS_INTERNALS") is True


def gains_schema(cls: type) -> Mapping[str, Any] | None:
    """``cls.schema()`` if the controller class declares one (:meth:`ControllerBase.schema`)."""
    fn = _callable(cls, "schema")
    return fn() if fn is not None else None


def _callable(obj: Any, name: str) -> Callable[..., Any] | None:
    fn = getattr(obj, name, None)
    return fn if callable(fn) else None
