# Labbadi et al. 2023, section 5.1 "Nominal model": no disturbances.
# The paper gives no duration, trajectory or initial state (its figures are lost);
# the choices below are documented in docs/scenarios.md. 8*pi s = two turns of the
# helix and the same horizon as the attitude windows of eqs. (102)-(104).
name: paper-nominal
description: >-
  Nominal quadrotor (Table 1), helix with yaw from a moderate initial error,
  no disturbances. The gains of every controller are tuned on this file (Remark 5).
duration: 8*pi
seed: 0
rates: {physics: 1000, control: 500}
vehicle: vehicles/paper-quad.yaml
initial_state:
  position: [0.8, 0.2, 0.8]     # reference starts at (1, 0, 1): 0.35 m away
  velocity: [0.0, 0.0, 0.0]     # at rest: 0.51 m/s velocity error
  euler: [0.0, 0.0, 0.0]
  euler_rate: [0.0, 0.0, 0.0]
reference:
  type: helix
  center: [0.0, 0.0]
  radius: 1.0          # m
  omega: 0.5           # rad/s: one turn per 4*pi s
  z0: 1.0              # m
  climb: 0.1           # m/s
  yaw: {offset: 0.0, amplitude: 0.5, omega: 0.5}   # psi_d = 0.5 sin(0.5 t) rad
controller: {name: foritsm}
disturbances: []
criteria:
  max_position_rms: 0.25        # m: loose sanity limits, not the paper's numbers
  max_position_error: 0.6       # m
  max_attitude_error: 0.5       # rad, after the first second
