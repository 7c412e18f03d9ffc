# Labbadi et al. 2023, section 5.1 "Increasing disturbance frequencies", eqs. (103)-(104).
# All windows end at 8*pi s as printed, so the run lasts 8*pi s.
name: paper-increasing-frequency
description: >-
  The nominal flight with the increasing-frequency disturbances of eqs. (103)-(104)
  (up to 100 rad/s), 8*pi s; gains unchanged from the nominal tuning.
duration: 8*pi
seed: 0
rates: {physics: 1000, control: 500}
vehicle: vehicles/paper-quad.yaml
initial_state:
  position: [0.8, 0.2, 0.8]
  velocity: [0.0, 0.0, 0.0]
  euler: [0.0, 0.0, 0.0]
  euler_rate: [0.0, 0.0, 0.0]
reference:
  type: helix
  center: [0.0, 0.0]
  radius: 1.0
  omega: 0.5
  z0: 1.0
  climb: 0.1
  yaw: {offset: 0.0, amplitude: 0.5, omega: 0.5}
controller: {name: foritsm}
disturbances:
  # eq. (103)
  - {type: sinusoids, axis: x, start: 0, end: pi,
     terms: [{amp: 1.0, freq: 4, fn: sin}, {amp: 1.0, freq: 4, fn: cos}]}
  - {type: sinusoids, axis: x, start: pi, end: 8*pi,
     terms: [{amp: 1.0, freq: 40, fn: sin}, {amp: 1.0, freq: 40, fn: cos}]}
  - {type: sinusoids, axis: y, start: 0, end: 5/7*pi,
     terms: [{amp: 1.0, freq: 5, fn: sin}, {amp: 1.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: y, start: 5/7*pi, end: 8*pi,
     terms: [{amp: 1.0, freq: 50, fn: sin}, {amp: 1.0, freq: 50, fn: cos}]}
  - {type: sinusoids, axis: z, start: 0, end: 2*pi,
     terms: [{amp: 1.0, freq: 5, fn: sin}, {amp: 1.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: z, start: 2*pi, end: 8*pi,
     terms: [{amp: 1.0, freq: 100, fn: sin}, {amp: 1.0, freq: 100, fn: cos}]}
  # eq. (104)
  - {type: sinusoids, axis: phi, start: 0, end: 2*pi,
     terms: [{amp: 3.0, freq: 5, fn: sin}, {amp: 3.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: phi, start: 2*pi, end: 8*pi,
     terms: [{amp: 1.0, freq: 100, fn: sin}, {amp: 1.0, freq: 100, fn: cos}]}
  - {type: sinusoids, axis: theta, start: 0, end: 2*pi,
     terms: [{amp: 1.6, freq: 5, fn: sin}, {amp: 1.6, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: theta, start: 2*pi, end: 8*pi,
     terms: [{amp: 1.6, freq: 5, fn: sin}, {amp: 1.6, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: psi, start: 0, end: 2*pi,
     terms: [{amp: 5.0, freq: 100, fn: sin}, {amp: 2.0, freq: 100, fn: cos}]}
  - {type: sinusoids, axis: psi, start: 2*pi, end: 8*pi,
     terms: [{amp: 1.0, freq: 100, fn: sin}, {amp: 1.0, freq: 100, fn: cos}]}
criteria:
  max_position_rms: 0.5
  max_position_error: 1.0
