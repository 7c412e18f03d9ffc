# GPS lost for 5 s (no fix) while flying the paper helix: the estimator
# dead-reckons on the IMU and the barometer, then recovers. Sensor faults act on
# the simulated sensors, so this one means something through the SITL pair only
# (the in-process loop flies on ideal sensors and says so).
# Position validity (docs/gcs.md, "Position loss"): the last fix before the outage
# is at 9.9 s, the next at 15.0 s, so the estimate passes EKF2_NOAID_TOUT (5 s) for
# the last 0.1 s only; the check fails that long, less than COM_POS_FS_DELAY (1 s):
# no failsafe, the helix flies on. A longer outage descends (gps-loss-failsafe.yaml).
name: gps-loss-5s
description: >-
  Paper helix with HIL_GPS reporting no fix from 10 s to 15 s.
duration: 25
seed: 3
vehicle: vehicles/paper-quad.yaml
initial_state: {position: [1.0, 0.0, 1.0]}
reference:
  type: helix
  radius: 1.0
  omega: 0.5
  z0: 1.0
  climb: 0.0
  yaw: 0.0
controller: {name: foritsm}
sensors:
  faults:
    - {type: gps_loss, start: 10, end: 15, mode: no_fix, label: GPS lost}
criteria:
  max_position_error: 2.0
  stays_airborne: {min_altitude: 0.3}
