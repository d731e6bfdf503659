# Study §11, simulation 3 (Fig. 18-23): random shapes ±25 µm; central vs outer-petal actuator force.
# The study reports forces "beyond the saturation level" with the precision kept (30-80 nm), so its run did not
# clip them: variant unclipped (controller.saturation: false); variant saturated clips at 0.2 N (Table 3).
name: sim03_random_25um
title: "Simulation 3: random shapes ±25 µm"
reference: "§11 simulation 3, Fig. 18-23"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true}
history: {kind: random, amplitude_m: 2.5e-5, steps: 10, seed: 3}
variants:
  unclipped: {controller.saturation: false}
  saturated: {controller.saturation: true}
quick: {history.steps: 2}
checks:
  - claim: "precision in the order of 30-80 nm at ±25 µm"
    source: "§11, Fig. 19"
    variant: unclipped
    metric: max_error_end_nm
    between: [30, 80]
  - claim: "precision ±200 nm at the end of each step"
    source: "§11 (requirement)"
    variant: unclipped
    metric: max_error_end_nm
    max: 200
  - claim: "control forces go beyond the 0.2 N saturation"
    source: "§11, Fig. 20-21"
    variant: unclipped
    metric: max_force_n
    min: 0.2
  - claim: "with forces clipped at 0.2 N: precision ±200 nm (the study does not say; our what-if)"
    source: "§11, Fig. 20-21; Table 3"
    variant: saturated
    metric: max_error_end_nm
    max: 200
  - claim: "an outer petal actuator needs more force than a central-mirror actuator"
    source: "§11, Fig. 20 vs Fig. 21"
    variant: unclipped
    metric: force_outer_petal_n
    relation: ">"
    other: {metric: force_central_n}
  - claim: "secondary-mirror LOS in a range of about 35 nm (checked 17.5-70 nm)"
    source: "§11, Fig. 22-23"
    variant: unclipped
    metric: los_all_nm
    between: [17.5, 70]
  - claim: "LOS < 100 nm without large rigid motions"
    source: "§12"
    variant: unclipped
    metric: los_all_nm
    max: 100
