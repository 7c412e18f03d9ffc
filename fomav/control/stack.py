"""The one per-step control path: estimator extras -> controller -> mixer.

Both the in-process loop (``fomav/scenario/``) and the SITL flight-controller
process call :meth:`ControlStack.update` once per control step, so they fly
identically. Per step it

1. fills ``state.euler_acc`` with a filtered derivative of ``state.euler_rate``
   (:class:`fomav.estimator.rate_derivative.RateDerivative`) and
   ``state.omega_r`` (Ω_r of eq. 49) from its own first-order model of the
   rotor speeds it commanded (the controller cannot see the real ones);
2. calls the controller;
3. checks the command (:mod:`fomav.control.check`: the first one in full, every
   later one a ``Command`` with finite thrust, torques and attitude target) and
   raises :class:`~fomav.control.check.ControllerFault` on one it cannot fly;
4. mixes ``(T, τ)`` into motor commands with priority saturation and hands the
   mixer's saturation directions back to the controller (if it has
   ``set_actuator_feedback``) for anti-windup at the next step.

The controller is any object with ``reset`` and ``update``; what else the stack
uses of it is declared by :class:`fomav.control.base.ControllerBase` and looked
up once per controller (:func:`fomav.control.base.controller_hooks`). The stack
is part of the per-step core (mavshared.compiled); the controller it calls may
be compiled (the built-in ones) or plain Python.

On the ground below hover thrust the flight controller calls :meth:`ControlStack.hold`
instead (ground handling: the controller's memories are held at reset, the
attitude target is level).
"""

from __future__ import annotations

import math

import cython
from cython.cimports.libc.math import isfinite

from fomav.control.airframe import Airframe
from fomav.control.base import Command, Controller, Reference, VehicleState, controller_hooks
from fomav.control.check import command_fault, first_command_fault
from fomav.estimator.rate_derivative import DEFAULT_CUTOFF_HZ

if cython.compiled:  # C-level calls: the built-in controllers' take_internals (sliding.pxd),
    # the mixer, the rate derivative, the dataclasses' fields (fomav.control.fields)
    from cython.cimports.fomav.control.fields import Fields
    from cython.cimports.fomav.control.mixer import Mixer, MixResult
    from cython.cimports.fomav.control.sliding import CascadedSlidingMode
    from cython.cimports.fomav.estimator.rate_derivative import RateDerivative
else:
    from fomav.control.fields import Fields
    from fomav.control.mixer import Mixer, MixResult
    from fomav.control.sliding import CascadedSlidingMode
    from fomav.estimator.rate_derivative import RateDerivative

# The fields the stack reads and sets (fomav.control.fields)
_STATE = Fields("t", "pos", "vel", "acc", "euler", "euler_rate", "euler_acc", "omega_r")
_COMMAND = Fields("thrust", "torque", "attitude_target", "internals")
# The mixer's internals, after the controller's: what it achieved, its limits, Ω_r.
MIX_NAMES: tuple[str, ...] = ("mix_thrust", "mix_tau_phi", "mix_tau_theta", "mix_tau_psi",
                              "mix_sat_rp", "mix_sat_thrust", "mix_sat_yaw", "omega_r")


@cython.final
@cython.cclass
class ControlStack:
    """``update(state, ref) -> (motor commands in [0, 1], Command)``."""

    # declared for the compiled callers in stack.pxd (the first six readonly to Python)
    controller: object  # set_controller() changes it
    af: object
    dt: cython.double
    mixer: Mixer
    derivative: RateDerivative
    last_mix: MixResult  # of the last step (None before it)
    _hooks: object  # ControllerHooks of the controller
    _seen: cython.bint  # the controller's first command was checked in full
    _lag: cython.double
    _spin: list
    _omega: list
    _pending: object  # the Command whose internals wait for finish_step (update(defer=True))
    _pending_fill: cython.bint  # ... and the controller fills its own part first
    _pending_omega_r: cython.double
    _pending_mix: MixResult  # whose feedback and rotor model wait (update(defer=True))
    _spent: MixResult  # the step before's, released by finish_step

    def __init__(
        self, controller: Controller, airframe: Airframe, dt: float,
        rate_derivative_hz: float = DEFAULT_CUTOFF_HZ,
    ) -> None:
        self.controller, self.af, self.dt = controller, airframe, dt
        self.mixer = Mixer(airframe)
        self.derivative = RateDerivative(dt, rate_derivative_hz, 3)
        tau = airframe.motor_time_constant
        self._lag = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
        self._spin = [-r.spin for r in airframe.rotors]  # Ω_r = Σ −spin_i ω_i
        self._hooks = controller_hooks(controller)
        self._seen = False
        self.last_mix = None
        self._spent = None
        self._pending = None
        self._pending_mix = None
        self.reset()

    def reset(self) -> None:
        """Forget filters and the rotor model (rotors assumed at hover speed)."""
        self._settle()
        self.controller.reset()
        self.derivative.reset()
        af = self.af
        hover = math.sqrt(af.hover_thrust / (len(af.rotors) * af.b))
        self._omega = [hover] * len(af.rotors)
        self.last_mix = None

    def set_controller(self, controller: Controller) -> None:
        """Fly ``controller`` from the next step (a retune in flight, fomav.params.live)."""
        self._settle()
        self.controller = controller
        self._hooks = controller_hooks(controller)
        self._seen = False

    def set_attitude_target(self, target: tuple[float, float, float] | None) -> bool:
        """Offboard attitude: ``(φ_d, θ_d, T)`` into the inner loop at the next update.

        The controller's outer loop still runs (its reference should hold the
        current position so its memories stay calm) but its ``φ_d, θ_d, T`` are
        replaced; ``ψ_d`` is ``ref.yaw``. ``None`` returns to position control.
        Controllers opt in with an ``attitude_target`` attribute (the built-in
        ones do; :class:`fomav.control.base.ControllerBase`); returns False when
        the controller has none.
        """
        if not self._hooks.attitude_target:
            return target is None
        self.controller.attitude_target = target  # type: ignore[attr-defined]
        return True

    @property
    def omega_r(self) -> float:
        """Ω_r from the modelled rotor speeds, rad/s."""
        self._advance_pending()
        return self._omega_r()

    @cython.cfunc
    def _omega_r(self) -> cython.double:
        """``Σ −spin_i ω_i`` left to right, as Python's ``sum`` adds."""
        total: cython.double = 0.0
        i: cython.Py_ssize_t
        s: cython.double
        w: cython.double
        for i in range(len(self._omega)):
            s, w = self._spin[i], self._omega[i]
            total += s * w
        return total

    def update(self, state: VehicleState, ref: Reference, defer: cython.bint = False
               ) -> tuple[list[float], Command]:
        """One step: ``(motor commands, Command)``.

        With ``defer`` the command's ``internals`` stay empty until :meth:`finish_step`
        (the flight controller's path: nothing before its actuator send reads them),
        which fills them with the same values in the same order; the controller leaves
        its own part to then if it can (:func:`fomav.control.base.defers_internals`).
        The mixer's saturation feedback to the controller and the rotor model's advance
        (both for the next step only) wait for :meth:`finish_step` too.
        """
        self._settle()  # the last step's, if finish_step was not called
        omega_r: cython.double = self._prepare(state)
        deferred = self._hooks.update_deferred if defer else None
        cmd = (self.controller.update(state, ref) if deferred is None
               else deferred(state, ref))
        S: Fields = _STATE
        self._check(cmd, S.get(state, 0))
        mix = self._mix(cmd)
        if defer:
            self._pending_mix = mix
            self._pending = cmd
            self._pending_fill = deferred is not None
            self._pending_omega_r = omega_r
        else:
            self._advance(mix)
            self._add_internals(cmd, omega_r)
        return mix.motors, cmd

    @cython.cfunc
    def _prepare(self, state: object) -> cython.double:
        """``state.euler_acc`` and ``state.omega_r`` filled in (see the module doc); Ω_r."""
        S: Fields = _STATE
        S.set(state, 6, self.derivative.step(S.get(state, 5)))
        omega_r: cython.double = self._omega_r()
        S.set(state, 7, omega_r)
        return omega_r

    @cython.cfunc
    def _check(self, cmd: object, t: cython.double) -> cython.void:
        """A command the stack can fly, or :class:`~fomav.control.check.ControllerFault`.

        The first command of a controller is checked in full (types, lengths); after
        that a type test and seven ``isfinite`` per step.
        """
        if not self._seen:
            fault = first_command_fault(cmd, self.controller, t)
            if fault is not None:
                raise fault
            self._seen = True
            return
        ok: cython.bint = type(cmd) is Command or isinstance(cmd, Command)
        C: Fields = _COMMAND
        if ok:
            try:
                tq = C.get(cmd, 1)
                at = C.get(cmd, 2)
                if type(tq) is tuple and type(at) is tuple:
                    tt: tuple = tq  # the usual case: items read in place
                    ta: tuple = at
                    ok = (len(tt) == 3 and len(ta) == 3 and isfinite(C.get(cmd, 0))
                          and isfinite(tt[0]) and isfinite(tt[1]) and isfinite(tt[2])
                          and isfinite(ta[0]) and isfinite(ta[1]) and isfinite(ta[2]))
                else:  # lists, arrays: what the mixer unpacks
                    a, b, c = tq
                    p, q, r = at
                    ok = (isfinite(C.get(cmd, 0)) and isfinite(a) and isfinite(b) and isfinite(c)
                          and isfinite(p) and isfinite(q) and isfinite(r))
            except (TypeError, ValueError):
                ok = False
        if not ok:
            raise command_fault(cmd, self.controller, t)

    def finish_step(self) -> None:
        """The controller's work of this step that only its next step needs, if it has any.

        A controller may define ``finish_step()`` (FORITSM: taking the step's
        inputs into its fractional memories); its next ``update`` does that work
        anyway when this was not called, with the same result. The SITL flight
        controller calls this once the actuator frame is sent, so it overlaps
        the simulator's integration instead of adding to the lockstep step.
        """
        self._settle()
        self._spent = None  # the last step's MixResult freed now, not before the next send
        finish = self._hooks.finish_step
        if finish is not None:
            finish()

    @cython.cfunc
    def _settle(self) -> cython.void:
        """What the last ``update(defer=True)`` left for after the send: the mixer's feedback
        and the rotor model, then the internals."""
        self._advance_pending()
        self._fill_internals()

    @cython.cfunc
    def _advance_pending(self) -> cython.void:
        mix = self._pending_mix
        if mix is not None:
            self._pending_mix = None
            self._advance(mix)

    @cython.cfunc
    def _fill_internals(self) -> cython.void:
        """The internals of the last ``update(defer=True)``: the controller's, then the stack's."""
        cmd = self._pending
        if cmd is None:
            return
        self._pending = None
        if self._pending_fill:
            fill = self._hooks.fill_internals
            fill()
        self._add_internals(cmd, self._pending_omega_r)

    def hold(self, state: VehicleState, ref: Reference) -> tuple[list[float], Command]:
        """One step on the ground below hover thrust: no memory builds up (docs/fc.md).

        A vehicle resting on the ground cannot follow attitude or position
        commands, so every integrating state would wind up against the ground
        contact (as PX4, whose rate and position controllers reset their
        integrals while landed). Per step: the controller is reset (FORITSM's
        fractional memories, ``S_I`` and ``U1``; Feng's ``U1``; PID's integrators;
        the command filter restarts at the measured attitude), run once to learn
        the thrust it wants now, and run again from reset with a level attitude
        target ``(0, 0, T cosφ_d cosθ_d)``: only the vertical part of its thrust,
        as PX4 zeroes horizontal thrust with ground contact. The caller releases
        the hold once that thrust reaches hover (the vehicle then lifts off).
        Controllers without ``attitude_target`` are only reset.
        """
        self._settle()
        omega_r: cython.double = self._prepare(state)
        ctrl = self.controller
        ctrl.reset()
        cmd = ctrl.update(state, ref)
        self._check(cmd, state.t)
        if self._hooks.attitude_target:
            att = cmd.attitude_target
            vertical = cmd.thrust * math.cos(att[0]) * math.cos(att[1])
            saved = ctrl.attitude_target  # type: ignore[attr-defined]
            ctrl.reset()
            ctrl.attitude_target = (0.0, 0.0, vertical)  # type: ignore[attr-defined]
            try:
                cmd = ctrl.update(state, ref)
            finally:
                ctrl.attitude_target = saved  # type: ignore[attr-defined]
            self._check(cmd, state.t)
        cmd.internals["ground_hold"] = 1.0
        mix = self._mix(cmd)
        self._advance(mix)
        self._add_internals(cmd, omega_r)
        return mix.motors, cmd

    @cython.cfunc
    def _mix(self, cmd: object) -> MixResult:
        """The mixer's allocation of ``cmd`` (its ``motors``: the motor commands)."""
        C: Fields = _COMMAND
        mix = self.mixer.mix(C.get(cmd, 0), C.get(cmd, 1))
        self._spent = self.last_mix  # kept until finish_step (freeing it is ~1 k)
        self.last_mix = mix
        return mix

    @cython.cfunc
    def _advance(self, mix: MixResult) -> cython.void:
        """Feed the mixer's saturation back to the controller, advance the rotor model."""
        feedback = self._hooks.feedback
        if feedback is not None:
            feedback(mix.direction)
        lag: cython.double = self._lag
        omega: list = self._omega
        wanted: list = mix.omega
        n: cython.Py_ssize_t = len(omega)
        if len(wanted) != n:
            raise ValueError(f"the mixer gave {len(wanted)} rotor speeds for {n} rotors")
        new: list = [0.0] * n
        i: cython.Py_ssize_t
        w: cython.double
        wc: cython.double
        for i in range(n):
            w, wc = omega[i], wanted[i]
            new[i] = w + lag * (wc - w)
        self._omega = new

    @cython.cfunc
    def _mix_internals(self, omega_r: cython.double
                       ) -> tuple[cython.double, cython.double, cython.double, cython.double,
                                  cython.double, cython.double, cython.double, cython.double]:
        """The mixer's part of the step's internals, in :data:`MIX_NAMES` order."""
        mix = self.last_mix
        achieved = mix.achieved
        return (achieved[0], achieved[1], achieved[2], achieved[3],
                1.0 if mix.sat_roll_pitch else 0.0, 1.0 if mix.sat_thrust else 0.0,
                1.0 if mix.sat_yaw else 0.0, omega_r)

    @cython.cfunc
    def _add_internals(self, cmd: object, omega_r: cython.double) -> cython.void:
        """The mixer's part of the step's internals (after the controller's)."""
        internals = cmd.internals
        v = self._mix_internals(omega_r)
        names: tuple = MIX_NAMES
        internals[names[0]] = v[0]
        internals[names[1]] = v[1]
        internals[names[2]] = v[2]
        internals[names[3]] = v[3]
        internals[names[4]] = v[4]
        internals[names[5]] = v[5]
        internals[names[6]] = v[6]
        internals[names[7]] = v[7]

    # --- the internals as values (the in-process recorder) ----------------------------
    def takes_internals(self) -> bool:
        """Whether :meth:`take_internals` serves this controller's ``update(defer=True)``:
        a sliding-mode controller that defers its internals (the built-in ones) and adds
        none of its own through the dict (``_add_internals`` not overridden)."""
        ctrl = self.controller
        return (self._hooks.update_deferred is not None
                and isinstance(ctrl, CascadedSlidingMode) and not _adds_internals(type(ctrl)))

    def internal_names(self) -> tuple:
        """The names :meth:`take_internals` writes the values of, in order."""
        return self.controller.internal_names() + MIX_NAMES

    @cython.ccall
    @cython.wraparound(False)  # bounds checked: a short array raises, never overruns
    def take_internals(self, out: cython.double[::1], k: cython.Py_ssize_t
                       ) -> cython.Py_ssize_t:
        """The last ``update(defer=True)``'s internals into ``out[k:]`` instead of its
        command's dict (which stays empty): the same values as :meth:`finish_step` would
        put there, in :meth:`internal_names` order; the index after them."""
        if self._pending is None or not self._pending_fill:
            raise ValueError("take_internals: no deferred step of a controller that takes them")
        self._pending = None
        ctrl: CascadedSlidingMode = self.controller
        k = ctrl.take_internals(out, k)
        v = self._mix_internals(self._pending_omega_r)
        out[k] = v[0]
        out[k + 1] = v[1]
        out[k + 2] = v[2]
        out[k + 3] = v[3]
        out[k + 4] = v[4]
        out[k + 5] = v[5]
        out[k + 6] = v[6]
        out[k + 7] = v[7]
        return k + 8


def _adds_internals(cls: type) -> bool:
    """Whether a subclass of CascadedSlidingMode overrides ``_add_internals`` (the dict's
    hook, which :meth:`ControlStack.take_internals` would pass by)."""
    for c in cls.__mro__:
        if c is CascadedSlidingMode:
            return False
        if "_add_internals" in vars(c):
            return True
    return False
