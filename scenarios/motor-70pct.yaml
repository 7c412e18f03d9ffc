# One motor at 70 % thrust (and reaction torque) from 5 s on, on the paper helix.
name: motor-70pct
description: >-
  Paper helix; motor 1 (front, index 0) delivers 70 % of its thrust and torque
  from t = 5 s to the end. Not announced to the controller.
duration: 8*pi
seed: 0
vehicle: vehicles/paper-quad.yaml
initial_state: {position: [0.8, 0.2, 0.8]}
reference:
  type: helix
  radius: 1.0
  omega: 0.5
  z0: 1.0
  climb: 0.1
  yaw: {offset: 0.0, amplitude: 0.5, omega: 0.5}
controller: {name: foritsm}
disturbances:
  - {type: motor, motor: 0, efficiency: 0.7, start: 5, label: motor 1 at 70 %}
criteria:
  max_position_rms: 0.5
  max_attitude_error: 0.6
