# Study §11, simulation 6 (Fig. 33-35): chess-square deformation of one petal mirror, ±2.5 µm.
name: sim06_chess_square
title: "Simulation 6: chess-square petal deformation ±2.5 µm"
reference: "§11 simulation 6, Fig. 33-35"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true}
history: {kind: chess_square, amplitude_m: 2.5e-6, group: 1, cell_m: 0.25, steps: 4}
quick: {history.steps: 2}
checks:
  - claim: "not a problem for the controller performance: ±200 nm at the end of each step"
    source: "§11, Fig. 34"
    metric: max_error_end_nm
    max: 200
  - claim: "the forces needed are highly over the saturation level"
    source: "§11, Fig. 35"
    metric: saturated
    is: true
  - claim: "LOS < 100 nm without large rigid motions"
    source: "§12"
    metric: los_all_nm
    max: 100
