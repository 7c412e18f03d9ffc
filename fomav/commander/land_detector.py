"""PX4's multicopter land detector: ground contact, then maybe landed, then landed.

PX4 (``src/modules/land_detector/MulticopterLandDetector.cpp``) goes through
three states, each entered only after its conditions held for
``LNDMC_TRIG_TIME / 3`` in a row and left at once when one fails, and each
changes what the flight stack does:

1. **ground contact**: a descent is commanded (the setpoint sinks at 0.9
   ``MPC_LAND_SPEED`` or faster), the thrust is low (at most 60 % of the way
   from ``MPC_THR_MIN`` to hover) and the vehicle moves neither vertically
   (``|v_z| ≤ LNDMC_Z_VEL_MAX``, and at most half that setpoint speed) nor
   horizontally (``|v_xy| ≤ LNDMC_XY_VEL_MAX``). PX4's position controller then
   drops its setpoint: no horizontal thrust, the thrust at its minimum
   (``MPC_THR_MIN``), integrators reset;
2. **maybe landed**: ground contact, the thrust at most 10 % of the way from
   ``MPC_THR_MIN`` to hover, roll/pitch rate ≤ ``LNDMC_ROT_MAX``. PX4 freezes
   the rate controller's integrators; the vertical and rotation limits widen
   2.5 times so that a settling vehicle does not fall back;
3. **landed**: maybe landed for another third: the commander says "Landing
   detected", the motors idle, ``COM_DISARM_LAND`` later it disarms.

Two differences, and why (docs/gcs.md, "Land detector"). The simulator's
accelerometer does not see the touchdown impact (the ground stops the vehicle
within one physics step and reports the reaction, not the shock), so the
estimate's vertical speed takes ~0.25 s to fall below ``LNDMC_Z_VEL_MAX``,
while the controllers push the thrust down within that time and tilt their
attitude target. The vehicle therefore also counts as resting (low thrust and
no vertical movement) when the ground is seen carrying it: the measured
vertical acceleration exceeds what the commanded thrust explains by
``FMV_LND_GND_ACC`` (PX4's own code leaves "an accelerometer based check for
vertical movement" as a TODO). ``FMV_LND_GND_ACC`` = 0 is PX4's test alone.
And a scenario reference that lands stays at the ground (PX4 lands on a descent
setpoint), so the thrust stays near hover: slow within 0.1 m of home height
(the simulator's flat ground) for 0.5 s counts as resting too.

Pure logic on the flown state; :class:`~fomav.commander.commander.Commander`
feeds it during a landing descent and acts on its states.
"""

from __future__ import annotations

import math

from fomav.control.base import VehicleState
from fomav.params.store import ParamStore

WIDEN = 2.5  # PX4: vertical-speed and rotation limits while maybe landed
DESCENT_SHARE = 0.9  # PX4: a descent is commanded at 0.9 MPC_LAND_SPEED or faster
LOW_THRUST_SHARE = 0.6  # PX4 (hover thrust known): ground contact at most this far to hover
# fomav's own rule: within GROUND_HEIGHT of home height (the simulator's flat ground) and
# slow for AT_GROUND_TIME s is resting too (what fomav's detector asked before PX4's stages)
GROUND_HEIGHT = 0.1  # m
AT_GROUND_TIME = 0.5  # s
MINIMAL_THRUST_SHARE = 0.1  # PX4: maybe landed at most this far from MPC_THR_MIN to hover


class Hysteresis:
    """True only after asked for ``delay`` s in a row; false at once (PX4's
    ``systemlib::Hysteresis`` with a delay from false to true only)."""

    __slots__ = ("state", "_since")

    def __init__(self) -> None:
        self.state = False
        self._since: float | None = None

    def update(self, want: bool, t: float, delay: float) -> bool:
        if not want:
            self.state, self._since = False, None
        elif not self.state:
            if self._since is None:
                self._since = t
            self.state = t - self._since >= delay
        return self.state


class LandDetector:
    """Ground contact -> maybe landed -> landed, updated once per control step."""

    def __init__(self, params: ParamStore, hover_thrust: float, thrust_max: float,
                 g: float) -> None:
        self.p = params
        self.hover_thrust, self.thrust_max, self.g = hover_thrust, thrust_max, g
        self.reset()

    def reset(self) -> None:
        """Back to flying (nothing detected): a new descent starts over."""
        self._contact, self._maybe, self._landed = Hysteresis(), Hysteresis(), Hysteresis()
        self._at_ground = Hysteresis()

    @property
    def ground_contact(self) -> bool:
        return self._contact.state

    @property
    def maybe_landed(self) -> bool:
        return self._maybe.state

    @property
    def landed(self) -> bool:
        return self._landed.state

    @property
    def thrust_min(self) -> float:
        """``MPC_THR_MIN`` in N: the thrust with ground contact."""
        return float(self.p.value("MPC_THR_MIN")) * self.thrust_max

    def descent_commanded(self, setpoint_vz: float) -> bool:
        """PX4's "in descend": the setpoint sinks at 0.9 ``MPC_LAND_SPEED`` or faster."""
        return setpoint_vz <= -DESCENT_SHARE * float(self.p.value("MPC_LAND_SPEED"))

    def update(self, t: float, state: VehicleState, thrust: float, descending: bool,
               height: float = math.inf, xy_known: bool = True) -> None:
        """One step: ``thrust`` is the last commanded (N), ``descending`` a commanded descent
        (:meth:`descent_commanded`), ``height`` the altitude above home (m); without a
        horizontal position (``xy_known`` False) horizontal movement is not tested (PX4: not
        known, taken as none)."""
        delay = float(self.p.value("LNDMC_TRIG_TIME")) / 3.0
        resting = self._resting(t, state, thrust, height)  # every step: its own hysteresis
        contact = (descending or self.maybe_landed or self.landed) and resting \
            and (not xy_known or math.hypot(state.vel[0], state.vel[1])
                 <= self.p.value("LNDMC_XY_VEL_MAX"))
        self._contact.update(contact, t, delay)
        self._maybe.update(self.ground_contact and self._settled(state, thrust), t, delay)
        self._landed.update(self.maybe_landed, t, delay)

    def _resting(self, t: float, state: VehicleState, thrust: float, height: float) -> bool:
        """No vertical movement and low thrust (PX4); or the ground seen carrying it; or
        slow at the ground's height for ``AT_GROUND_TIME`` (fomav's)."""
        p = self.p
        limit = min(float(p.value("LNDMC_Z_VEL_MAX")),  # PX4: at most half the descent's
                    0.5 * DESCENT_SHARE * float(p.value("MPC_LAND_SPEED")))
        limit *= WIDEN if self.maybe_landed else 1.0
        slow = abs(state.vel[2]) <= limit
        at_ground = self._at_ground.update(slow and height < GROUND_HEIGHT, t, AT_GROUND_TIME)
        if at_ground or self.carried(state, thrust):
            return True
        low = self.thrust_min + LOW_THRUST_SHARE * (self.hover_thrust - self.thrust_min)
        return slow and thrust <= low

    def carried(self, state: VehicleState, thrust: float) -> bool:
        """The ground carries the vehicle: it accelerates upward by ``FMV_LND_GND_ACC`` more
        than the thrust explains (``T cosφ cosθ / m - g``, m from the hover thrust)."""
        need = float(self.p.value("FMV_LND_GND_ACC"))
        if need <= 0.0:
            return False
        phi, theta = state.euler[0], state.euler[1]
        from_thrust = self.g * (thrust * math.cos(phi) * math.cos(theta) / self.hover_thrust
                                - 1.0)
        return state.acc[2] - from_thrust >= need

    def _settled(self, state: VehicleState, thrust: float) -> bool:
        """PX4's maybe-landed conditions besides ground contact: minimal thrust, no rotation."""
        low = self.thrust_min + MINIMAL_THRUST_SHARE * (self.hover_thrust - self.thrust_min)
        rot = math.degrees(math.hypot(state.euler_rate[0], state.euler_rate[1]))
        limit = float(self.p.value("LNDMC_ROT_MAX")) * (WIDEN if self.maybe_landed else 1.0)
        return thrust <= low and rot <= limit
