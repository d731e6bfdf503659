# Segmented mirror: three glass segments (the mirror side of the actuators), their back-plates, and the
# actuator bushes joining them.
components:
  segment_1:   {grids: [[1000, 1044]], mirror: true}   # a range may span ids that are not grids
  segment_2:   {pids: [12], mirror: true}
  segment_3:   {pids: [13], mirror: true}
  backplate_1: {pids: [21]}
  backplate_2: {pids: [22]}
  backplate_3: {grids: [[3500, 3544]]}
  actuators:   {pids: [30], connector: true}
