# Study §11, simulation 7 (Fig. 36-37): the first 100 elastic mode shapes that move the mirrors, one per step,
# each scaled to ±50 µm; the maximum error of each step (Fig. 37, figure *_step_error.png). At ±50 µm the forces
# go well beyond 0.2 N; the study's statement is about the precision (as in simulations 3 and 6, whose forces it
# reports beyond saturation), so forces are not clipped here (controller.saturation: false; sim03/sim06 have
# the clipped what-if).
name: sim07_mode_shapes
title: "Simulation 7: first 100 mirror mode shapes ±50 µm"
reference: "§11 simulation 7, Fig. 36-37"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true, saturation: false}
history: {kind: mode_shapes, amplitude_m: 5.0e-5, steps: 100}
output: {decimate: 8}
quick: {history.steps: 2}
checks:
  - claim: "even at ±50 µm the requested precision is guaranteed once the response reaches steady state"
    source: "§11, Fig. 37"
    metric: max_error_end_nm
    max: 200
