# Study §11, simulation 6 (Fig. 33-35): chess-square deformation of one petal mirror, ±2.5 µm. The study's forces
# are "highly over the saturation level" with no problem for the precision, so its run did not clip them:
# variant unclipped (controller.saturation: false); variant saturated clips at 0.2 N (Table 3).
name: sim06_chess_square
title: "Simulation 6: chess-square petal deformation ±2.5 µm"
reference: "§11 simulation 6, Fig. 33-35"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true}
history: {kind: chess_square, amplitude_m: 2.5e-6, group: 1, cell_m: 0.25, steps: 4}
variants:
  unclipped: {controller.saturation: false}
  saturated: {controller.saturation: true}
quick: {history.steps: 2}
checks:
  - claim: "not a problem for the controller performance: ±200 nm at the end of each step"
    source: "§11, Fig. 34"
    variant: unclipped
    metric: max_error_end_nm
    max: 200
  - claim: "the forces needed are highly over the saturation level (checked: above 0.2 N)"
    source: "§11, Fig. 35"
    variant: unclipped
    metric: max_force_n
    min: 0.2
  - claim: "with forces clipped at 0.2 N: precision ±200 nm (the study does not say; our what-if)"
    source: "§11, Fig. 35; Table 3"
    variant: saturated
    metric: max_error_end_nm
    max: 200
  - claim: "LOS < 100 nm without large rigid motions"
    source: "§12"
    variant: unclipped
    metric: los_all_nm
    max: 100
