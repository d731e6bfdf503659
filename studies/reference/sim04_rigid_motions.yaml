# Study §11, simulation 4 (Fig. 24-31): rigid pistons of every mirror in ±0.5 mm; baseline (6 Hz) vs stiffened
# (>= 20 Hz) petal hinges; 2 Hz vs 0.25 Hz command steps; secondary-mirror line of sight.
name: sim04_rigid_motions
title: "Simulation 4: rigid motions ±0.5 mm"
reference: "§11 simulation 4, Fig. 24-31"
model: {preset: standard, hinge: stiffened}
controller: {control_hz: 4000, attitude: true}
history: {kind: rigid, amplitude_m: 5.0e-4, steps: 8, step_s: 0.5, seed: 4}
variants:
  stiffened_2hz: {}
  baseline_2hz: {model.hinge: baseline}
  stiffened_0p25hz: {history.step_s: 4.0, history.steps: 3}
quick: {history.steps: 2}
checks:
  - claim: "with >= 20 Hz petal hinges the requested precision is reached in the last 20 % of the step"
    source: "§11, Fig. 25"
    variant: stiffened_2hz
    metric: settle_fraction_max
    max: 0.8
  - claim: "with >= 20 Hz petal hinges: ±200 nm at the end of each step"
    source: "§11, Fig. 25"
    variant: stiffened_2hz
    metric: max_error_end_nm
    max: 200
  - claim: "rigid-motion transients need >= 20 Hz hinges: the baseline (6 Hz) hinges miss ±200 nm"
    source: "§11, Fig. 26; §3"
    variant: baseline_2hz
    metric: max_error_end_nm
    min: 200
  - claim: "very low force level to control rigid motions (below the 0.2 N saturation)"
    source: "§11, Fig. 27"
    variant: stiffened_2hz
    metric: saturated
    is: false
  - claim: "LOS around 300 nm with peaks of about 600 nm during the transients (checked 300-1200 nm)"
    source: "§11, Fig. 28-29"
    variant: stiffened_2hz
    metric: los_all_nm
    between: [300, 1200]
  - claim: "after the transient the LOS comes back below 200 nm"
    source: "§11, Fig. 30"
    variant: stiffened_2hz
    metric: los_settled_nm
    max: 200
  - claim: "with 0.25 Hz command steps the LOS after the transient is below 30 nm"
    source: "§11, Fig. 31"
    variant: stiffened_0p25hz
    metric: los_settled_nm
    max: 30
