# Study §11, simulation 1 (Fig. 11): a simple step of every actuator, Table 2 (4000 Hz) controller, attitude loop on.
name: sim01_step
title: "Simulation 1: step response"
reference: "§11 simulation 1, Fig. 11"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true}
history: {kind: step, amplitude_m: 1.0e-6, steps: 2, step_s: 0.5}
quick: {history.steps: 2}
checks:
  - claim: "reaches the commanded position within ±200 nm at the end of each step, stable"
    source: "§11, Fig. 11"
    metric: max_error_end_nm
    max: 200
