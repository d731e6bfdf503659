# Study §11, simulation 3 (Fig. 18-23): random shapes ±25 µm; central vs outer-petal actuator force.
name: sim03_random_25um
title: "Simulation 3: random shapes ±25 µm"
reference: "§11 simulation 3, Fig. 18-23"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true}
history: {kind: random, amplitude_m: 2.5e-5, steps: 10, seed: 3}
quick: {history.steps: 2}
checks:
  - claim: "precision in the order of 30-80 nm at ±25 µm"
    source: "§11, Fig. 19"
    metric: max_error_end_nm
    between: [30, 80]
  - claim: "precision ±200 nm at the end of each step"
    source: "§11 (requirement)"
    metric: max_error_end_nm
    max: 200
  - claim: "control forces go beyond the 0.2 N saturation"
    source: "§11, Fig. 20-21"
    metric: saturated
    is: true
  - claim: "an outer petal actuator needs more force than a central-mirror actuator"
    source: "§11, Fig. 20 vs Fig. 21"
    metric: force_outer_petal_n
    relation: ">"
    other: {metric: force_central_n}
  - claim: "secondary-mirror LOS in a range of about 35 nm (checked 17.5-70 nm)"
    source: "§11, Fig. 22-23"
    metric: los_all_nm
    between: [17.5, 70]
  - claim: "LOS < 100 nm without large rigid motions"
    source: "§12"
    metric: los_all_nm
    max: 100
