"""The controller interface shared by FORITSM, Feng 2014, PID and user controllers.

A controller is a pure, stateful object with no I/O: :class:`VehicleState` and
:class:`Reference` in, :class:`Command` out, once per control step of a fixed
``dt``. The same object flies in process (tests, tuning) and inside the SITL
flight-controller process. A researcher plugs in their own by import path
``package.module:Class`` (see :func:`fomav.control.load_controller`).

All quantities are in the paper's frames (world NWU z-up, body FLU, ZYX Euler
``φ, θ, ψ``; see :mod:`mavshared.frames`) and SI units.
"""

from __future__ import annotations

from collections.abc import Mapping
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
