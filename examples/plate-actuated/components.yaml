# A flat steel plate (pyNastran's plate_py test deck, written by Femap for NX Nastran in inch, lbf and s:
# 2.0 x 1.0 x 0.125 in, 20 x 10 CQUAD4) that has no actuators and no supports of its own. The map clamps
# its edges and adds 20 actuators against ground on a 5 x 4 pattern of interior grids.
components:
  plate: {pids: [1], mirror: true}
actuators_added:
  # columns x = 0.2, 0.6, 1.0, 1.4, 1.8 in; rows y = 0.2, 0.4, 0.6, 0.8 in: every second grid of a column
  - grids: [[71, 77, 2], [107, 113, 2], [143, 149, 2], [179, 185, 2], [215, 221, 2]]
    direction: [0, 0, 1]        # basic z, out of the plate
    reacts_on: ground           # S = n·u_grid; the reaction goes to the nearest clamped edge grid
supports:
  - {grids: [[1, 60]], dofs: 123456}   # grids 1-60 are the plate's edge
