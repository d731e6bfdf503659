# Study §11, Fig. 41-45: the attitude loop (Table 1: 4 Hz, K_P 50, K_D 700, 0.1 N·m) with null and non-null
# commanded angles, and the same mirror history with the attitude loop on and off.
name: attitude
title: "Attitude: null and commanded angles, loop on vs off"
reference: "§11, Fig. 41-45"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true}
history: {kind: random, amplitude_m: 2.0e-6, steps: 10, seed: 41}
variants:
  null_angles: {}
  commanded_angles: {history.attitude_rad: [5.0e-3, 0.0, 0.0], history.step_s: 4.0, history.steps: 10}
  loop_on: {history.attitude_rad: [5.0e-3, 0.0, 0.0], history.steps: 12}
  loop_off: {history.attitude_rad: [5.0e-3, 0.0, 0.0], history.steps: 12, controller.attitude: false}
quick: {history.steps: 2}
checks:
  - claim: "the attitude controller maintains the null reference (no number in the study; checked < 1 µrad)"
    source: "§11, Fig. 41-42"
    variant: null_angles
    metric: attitude_max_rad
    max: 1.0e-6
  - claim: "the attitude controller reaches and maintains commanded angles (checked: within 10 % at the end)"
    source: "§11, Fig. 43"
    variant: commanded_angles
    metric: attitude_final_fraction
    max: 0.1
  - claim: "the attitude torque saturates (0.1 N·m) on the way to the commanded angles"
    source: "§11, Fig. 44"
    variant: commanded_angles
    metric: torque_max_nm
    min: 0.0999
  - claim: "no significant interaction: the mirror precision with the attitude loop on and off differs by < 50 nm"
    source: "§11, Fig. 45; §12"
    variant: loop_on
    metric: max_error_end_nm
    relation: "~"
    other: {variant: loop_off}
    tolerance: 50
  - claim: "with the satellite rotating, ±200 nm at the end of each step"
    source: "§11, Fig. 45"
    variant: loop_on
    metric: max_error_end_nm
    max: 200
