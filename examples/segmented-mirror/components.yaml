# Segmented mirror: three glass segments, their back-plates, and the actuator bushes joining them.
components:
  segment_1:   {grids: [[1000, 1044]]}   # a range may include ids that are not grids
  segment_2:   {pids: [12]}
  segment_3:   {pids: [13]}
  backplate_1: {pids: [21]}
  backplate_2: {pids: [22]}
  backplate_3: {grids: [[3500, 3544]]}
  actuators:   {pids: [30], connector: true}
