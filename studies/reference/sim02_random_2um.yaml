# Study §11, simulation 2 (Fig. 12-17): random small deformations ±2 µm.
name: sim02_random_2um
title: "Simulation 2: random shapes ±2 µm"
reference: "§11 simulation 2, Fig. 12-17"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true}
history: {kind: random, amplitude_m: 2.0e-6, steps: 10, seed: 2}
quick: {history.steps: 2}
checks:
  - claim: "precision ±200 nm at the end of each step"
    source: "§11 (requirement)"
    metric: max_error_end_nm
    max: 200
  - claim: "bang-bang limit cycle keeps the mirror within ±30 nm of the command"
    source: "§11, Fig. 13"
    metric: max_error_end_nm
    max: 30
  - claim: "±200 nm at the end of each step in which no force saturated (the study's ±2 µm history stays below 0.2 N)"
    source: "§11, Fig. 13 and 15"
    metric: max_error_unsaturated_nm
    max: 200
  - claim: "maximum force below the 0.2 N saturation"
    source: "§11, Fig. 15"
    metric: saturated
    is: false
  - claim: "secondary-mirror LOS displacements always below 10 nm"
    source: "§11, Fig. 16-17"
    metric: los_all_nm
    max: 10
  - claim: "LOS < 100 nm without large rigid motions"
    source: "§12"
    metric: los_all_nm
    max: 100
