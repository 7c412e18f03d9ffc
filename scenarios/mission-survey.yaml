# A mission flown by the commander, as a ground station would upload it:
# from the ground, take off, three waypoints (one with a hold and a yaw), land.
name: mission-survey
description: >-
  Takeoff to 2 m, a square leg with a 2 s hold and a turn, land at (2, 2).
duration: 40
seed: 0
vehicle: vehicles/paper-quad.yaml
initial_state: {position: [0, 0, 0]}
mission:
  - {type: takeoff, altitude: 2.0}
  - {type: waypoint, position: [3, 0, 2], hold: 2}
  - {type: waypoint, position: [3, 2, 2.5], yaw: 1.57}
  - {type: waypoint, position: [2, 2, 2]}
  - {type: land, position: [2, 2]}
criteria:
  lands_within: {time: 40, distance: 0.3, at: [2, 2]}
  max_position_error: 1.0
