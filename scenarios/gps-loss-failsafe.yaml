# The GPS lost for 10 s during a mission, with PX4's position-loss failsafe
# (docs/gcs.md, "Position loss"): the estimator dead-reckons EKF2_NOAID_TOUT (5 s),
# then the position is invalid and, COM_POS_FS_DELAY (1 s) later, the commander
# descends (no RC: PX4's Descend) and lands where the vehicle is; the fix coming
# back at 20 s does not undo it. A study that wants the mission flown on dead
# reckoning instead switches the failsafe off with
#   params: {COM_POS_FS_DELAY: 100}
name: gps-loss-failsafe
description: >-
  Mission from the ground (takeoff to 3 m, hold, land) with HIL_GPS reporting no fix
  from 10 s to 20 s: Descend at 15.9 s, landed and disarmed before the mission's end.
duration: 35
seed: 0
vehicle: vehicles/paper-quad.yaml
initial_state: {position: [0, 0, 0]}
mission:
  - {type: takeoff, altitude: 3.0}
  - {type: loiter_time, position: [0, 0, 3], time: 20}
  - {type: land, position: [0, 0]}
sensors:
  faults:
    - {type: gps_loss, start: 10, end: 20, mode: no_fix, label: GPS lost}
criteria:
  # the mission alone would land at ~35 s; the failsafe's Descend lands by 25 s, where
  # the vehicle drifted to (the attitude on the gyro alone drifts while the GPS is out)
  lands_within: {time: 25}
