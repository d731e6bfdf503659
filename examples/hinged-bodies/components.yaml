# Hinged bodies: the mirror panel and its back-plate (one body with the actuators between them), the
# base, and the hinge bushes joining back-plate and base.
components:
  mirror:    {pids: [1], mirror: true}
  backplate: {pids: [2]}
  base:      {grids: [[3000, 3044]]}
  actuators: {pids: [30], connector: true}
  hinge:     {pids: [40], connector: true}
