# Truss mirror: two hexagonal glass segments (the mirror side of the actuators), their reaction plates,
# the truss they are mounted on, a calibration mass on three rods, and the actuator and mount bushes.
components:
  segment_1:   {pids: [11], mirror: true}
  segment_2:   {pids: [12], mirror: true}
  reaction_1:  {pids: [21]}
  reaction_2:  {pids: [22]}
  truss:       {pids: [40, 41]}
  calibration: {pids: [61, 62, 63]}
  actuators:   {pids: [30], connector: true}
  mounts:      {pids: [50], connector: true}
