# Study §11, simulation 5 (Fig. 32): rigid pistons plus deformations, together within ±0.25 mm (stiffened hinges,
# the design simulation 4 calls for).
name: sim05_rigid_deformation
title: "Simulation 5: rigid motions + deformation ±0.25 mm"
reference: "§11 simulation 5, Fig. 32"
model: {preset: standard, hinge: stiffened}
controller: {control_hz: 4000, attitude: true}
history: {kind: rigid_plus_deformation, amplitude_m: 2.5e-4, deformation_fraction: 0.1, steps: 8, seed: 5}
quick: {history.steps: 2}
checks:
  - claim: "the requested tolerances are satisfied in the last 40 % of the command step"
    source: "§11, Fig. 32"
    metric: settle_fraction_max
    max: 0.6
  - claim: "±200 nm at the end of each step"
    source: "§11 (requirement)"
    metric: max_error_end_nm
    max: 200
