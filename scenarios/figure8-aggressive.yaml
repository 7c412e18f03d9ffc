# An aggressive figure-eight: 4 m x 2 m at 1.2 rad/s (up to 2.4 m/s and about
# 6 m/s^2 lateral, a 30 deg bank), yaw swinging +-0.8 rad.
name: figure8-aggressive
description: >-
  Lemniscate of Gerono (a = 2 m, b = 1 m) at omega = 1.2 rad/s, 2 m up, yaw
  0.8 sin(1.2 t); two and a half laps.
duration: 13
seed: 0
vehicle: vehicles/paper-quad.yaml
initial_state: {position: [0, 0, 2]}
reference:
  type: figure8
  center: [0, 0, 2]
  a: 2.0
  b: 1.0
  omega: 1.2
  yaw: {amplitude: 0.8, omega: 1.2}
controller: {name: foritsm}
criteria:
  max_position_rms: 0.5
  max_position_error: 1.0
  max_attitude_error: 0.6
