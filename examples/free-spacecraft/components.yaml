# Free-free spacecraft: the bus (with the instrument grid on its RBE3), the hinged wing, the mirror (the
# mirror side of the actuators) and its back-plate with the bipod apex grids, the bipods and actuators.
components:
  bus:       {pids: [1], grids: [7001]}
  wing:      {pids: [5]}
  mirror:    {pids: [11], mirror: true}
  backplate: {pids: [12], grids: [[6001, 6003]]}
  bipods:    {pids: [70], connector: true}
  actuators: {pids: [30], connector: true}
