# Labbadi et al. 2023, section 5.1 "Increasing disturbance amplitudes", eqs. (101)-(102).
# Position disturbances (101) run to 80 s as printed; attitude disturbances (102)
# end at 8*pi s as printed. Eq. (102) names D_phi twice: the third pair is D_psi
# (docs/scenarios.md, NOTES 9). D_x..D_psi enter eq. (49) as the paper adds them.
name: paper-increasing-amplitude
description: >-
  The nominal flight with the increasing-amplitude disturbances of eqs. (101)-(102),
  80 s; gains unchanged from the nominal tuning.
duration: 80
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
  # eq. (101)
  - {type: sinusoids, axis: x, start: 0, end: pi,
     terms: [{amp: 1.0, freq: 4, fn: sin}, {amp: 1.0, freq: 4, fn: cos}]}
  - {type: sinusoids, axis: x, start: pi, end: 80,
     terms: [{amp: 1.3, freq: 4, fn: sin}, {amp: 1.3, freq: 4, fn: cos}]}
  - {type: sinusoids, axis: y, start: 0, end: 5/7*pi,
     terms: [{amp: 1.0, freq: 5, fn: sin}, {amp: 1.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: y, start: 5/7*pi, end: 80,
     terms: [{amp: 1.1, freq: 5, fn: sin}, {amp: 1.4, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: z, start: 0, end: 2*pi,
     terms: [{amp: 1.0, freq: 5, fn: sin}, {amp: 1.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: z, start: 2*pi, end: 80,
     terms: [{amp: 2.0, freq: 4, fn: sin}, {amp: 2.0, freq: 5, fn: cos}]}
  # eq. (102)
  - {type: sinusoids, axis: phi, start: 0, end: 2*pi,
     terms: [{amp: 1.3, freq: 5, fn: sin}, {amp: 1.3, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: phi, start: 2*pi, end: 8*pi,
     terms: [{amp: 4.0, freq: 5, fn: sin}, {amp: 4.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: theta, start: 0, end: 2*pi,
     terms: [{amp: 1.6, freq: 5, fn: sin}, {amp: 1.6, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: theta, start: 2*pi, end: 8*pi,
     terms: [{amp: 4.0, freq: 5, fn: sin}, {amp: 4.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: psi, start: 0, end: 2*pi,      # printed as D_phi (NOTES 9)
     terms: [{amp: 1.5, freq: 5, fn: sin}, {amp: 2.0, freq: 5, fn: cos}]}
  - {type: sinusoids, axis: psi, start: 2*pi, end: 8*pi,   # printed as D_phi (NOTES 9)
     terms: [{amp: 5.0, freq: 4, fn: sin}, {amp: 5.0, freq: 5, fn: cos}]}
criteria:
  max_position_rms: 0.5
  max_position_error: 1.0
