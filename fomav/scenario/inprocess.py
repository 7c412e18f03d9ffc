"""The in-process closed loop: the paper's model and the flight stack, no network.

Orchestration (it may import both ``sim`` and ``fomav``): physics at
``rates.physics`` with the model's RK4, one :class:`ControlStack` update every
``physics/control`` steps with the motor commands held in between, the
scenario's disturbances evaluated at every physics step, and ideal sensors:
true position, velocity, Euler angles and rates, and ``acc`` from the
accelerometer path the SITL pair uses (specific force rotated to the world plus
gravity). Returns a transport-neutral :class:`RunResult`. Part of the per-step
core (mavshared.compiled): the loop runs compiled, calling the compiled model,
stack and recorder.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cython

from fomav.control import build_controller
from fomav.control.airframe import load_airframe
from fomav.control.base import VehicleState
from fomav.control.check import ControllerFault
from fomav.control.stack import ControlStack
from fomav.errors import UserError
from fomav.scenario.events import scenario_events
from fomav.scenario.progress import FlightBar
from fomav.scenario.result import RunResult
from fomav.scenario.schema import Scenario
from fomav.scenario.simcheck import check_sim_side
from sim.disturbances import DisturbanceSet
from sim.vehicle import VehicleParams

if cython.compiled:  # C-level calls and state reads (the .pxd files); the interpreter
    # imports the same
    from cython.cimports.fomav.scenario.result import RunRecorder
    from cython.cimports.libc.math import fabs
    from cython.cimports.mavshared.frames import body_to_world, euler_to_matrix
    from cython.cimports.sim.model import Quadrotor
else:
    from math import fabs

    from fomav.scenario.result import RunRecorder
    from mavshared.frames import body_to_world, euler_to_matrix
    from sim.model import Quadrotor

# The vehicle counts as lost (run stopped, ``diverged_at`` set) beyond these.
LOST_POSITION_ERROR = 50.0  # m
LOST_TILT = 1.5  # rad, |φ| or |θ|: flipped
PROGRESS_EVERY = 0.5  # s of simulated time between progress-bar updates


def sim_inputs(scenario: Scenario) -> tuple[VehicleParams, DisturbanceSet]:
    """The simulator's view of the scenario (vehicle with its overrides, disturbances).

    Validated by the simulator's own loader before anything flies
    (:func:`fomav.scenario.simcheck.check_sim_side`): a one-line :class:`UserError`.
    """
    world = check_sim_side(scenario)
    if world.sitl_only:  # docs/scenarios.md: the in-process loop has ideal sensors, no link
        print(f"fomav: warning: {scenario.source}: {' and '.join(world.sitl_only)} act only in "
              "the SITL pair; the in-process loop ignores them", file=sys.stderr)
    if scenario.params:  # autopilot parameters: the FC's commander reads them
        print(f"fomav: warning: {scenario.source}: params act only in the SITL pair; the "
              "in-process loop ignores them", file=sys.stderr)
    return world.params, world.disturbances


def run_in_process(scenario: Scenario, controller: str | None = None,
                   gains: str | Path | Mapping[str, Any] | None = None,
                   progress: bool = False, duration: float | None = None) -> RunResult:
    """Fly ``scenario`` in process and record it.

    ``controller`` is ``foritsm|feng2014|pid|pkg.mod:Class`` (default: the
    scenario's), ``gains`` a gains file or mapping, ``duration`` overrides the
    scenario's (tuning uses a shorter horizon). The run stops early, with
    ``diverged_at`` set, if the vehicle is lost, and with ``meta["controller_fault"]``
    (one line) at a command the stack cannot fly (:mod:`fomav.control.check`).
    """
    if scenario.mission is not None:
        raise UserError(f"{scenario.source}: key 'mission': missions are flown by the "
                        "commander in the SITL pair; run without --in-process (or fly a "
                        "'waypoints' reference in process)")
    params, dist = sim_inputs(scenario)
    airframe = load_airframe(scenario.vehicle)
    rates = scenario.rates
    dt_phys: cython.double = 1.0 / rates.physics
    n_sub: cython.Py_ssize_t = rates.substeps
    dt_ctrl: cython.double = n_sub * dt_phys
    ctrl = build_controller(scenario, airframe, dt_ctrl, controller, gains)
    stack = ControlStack(ctrl, airframe, dt_ctrl)
    init = scenario.initial_state
    quad: Quadrotor = Quadrotor(params, init.position, init.velocity, init.euler,
                                init.euler_rate)
    if scenario.ground:
        quad.ground_z = 0.0
    reference = scenario.reference
    horizon = scenario.duration if duration is None else duration
    n_steps: cython.Py_ssize_t = max(1, round(horizon * rates.control))
    recorder: RunRecorder = RunRecorder(n_steps)
    bar = FlightBar(n_steps * dt_ctrl) if progress else None
    every: cython.Py_ssize_t = max(1, round(PROGRESS_EVERY * rates.control))
    g: cython.double = params.g
    lost_e2: cython.double = LOST_POSITION_ERROR**2
    lost_tilt: cython.double = LOST_TILT
    diverged_at = None
    wall0 = time.perf_counter()
    apply = dist.apply  # the simulator's own per-step hook: wind, payload, motors, D
    calm: cython.bint = len(dist) == 0  # nothing to apply (sim.server skips it alike)
    still = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    update = stack.update
    take: cython.bint = stack.takes_internals()
    sample = reference.sample
    interrupted = False
    fault: ControllerFault | None = None
    k: cython.Py_ssize_t
    j: cython.Py_ssize_t
    t: cython.double
    ex: cython.double
    ey: cython.double
    ez: cython.double
    x: cython.double[::1]
    fb: tuple[cython.double, cython.double, cython.double]
    aw: tuple[cython.double, cython.double, cython.double]
    try:  # Ctrl-C: stop here and keep what was flown (the runner scores and writes it)
        for k in range(n_steps):
            t = k * dt_ctrl
            x = quad.x  # the model's state in place: x y z ẋ ẏ ż φ θ ψ φ̇ θ̇ ψ̇
            pos, vel = (x[0], x[1], x[2]), (x[3], x[4], x[5])
            euler, euler_rate = (x[6], x[7], x[8]), (x[9], x[10], x[11])
            ref = sample(t)
            rp = ref.pos
            ex, ey, ez = x[0] - rp[0], x[1] - rp[1], x[2] - rp[2]
            if not (ex * ex + ey * ey + ez * ez < lost_e2
                    and fabs(x[6]) < lost_tilt and fabs(x[7]) < lost_tilt):
                diverged_at = t  # NaN fails every comparison above and lands here too
                break
            fb = quad.specific_force_body()
            aw = body_to_world(euler_to_matrix(x[6], x[7], x[8]), fb)
            state = VehicleState(t, pos, vel, (aw[0], aw[1], aw[2] - g), euler, euler_rate)
            motors, cmd = update(state, ref, take)
            d0 = still if calm else apply(quad, t)
            quad.step(dt_phys, motors, d0)
            for j in range(1, n_sub):
                quad.step(dt_phys, motors, still if calm else apply(quad, t + j * dt_phys))
            if take:  # the internals straight from the controller's C arrays into the table
                recorder.add_taken(t, pos, vel, euler, euler_rate, ref, cmd.attitude_target,
                                   cmd.thrust, cmd.torque, motors, d0, stack)
            else:
                recorder.add(t, pos, vel, euler, euler_rate, ref, cmd.attitude_target,
                             cmd.thrust, cmd.torque, motors, d0, cmd.internals)
            if bar is not None and (k + 1) % every == 0:
                wall = time.perf_counter() - wall0
                bar.advance((k + 1) * dt_ctrl,
                            f"{(k + 1) * dt_ctrl / max(wall, 1e-9):.1f}x real time")
    except KeyboardInterrupt:
        interrupted = True
    except ControllerFault as exc:  # the run ends at that step and fails (its criteria)
        fault = exc
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    flown = len(recorder) * dt_ctrl
    meta = {
        "scenario": scenario.name,
        "source": str(scenario.source),
        "controller": getattr(ctrl, "name", type(ctrl).__name__),
        "transport": "in-process",
        "rates": {"physics": rates.physics, "control": rates.control},
        "duration": flown if interrupted or fault is not None else n_steps * dt_ctrl,
        "seed": scenario.seed,
        "wall_time": wall,
        "real_time_factor": flown / wall if wall > 0 else math.inf,
        "nan_motor_commands": quad.nan_commands,
        "interrupted": interrupted,
        "controller_fault": None if fault is None else str(fault),
        "not_applied": [key for key in ("sensors", "link_faults") if getattr(scenario, key)],
        "events": scenario_events(scenario),
    }
    return recorder.build(meta, diverged_at)
