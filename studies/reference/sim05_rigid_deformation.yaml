# Study §11, simulation 5 (Fig. 32): rigid pistons plus deformations, together within ±0.25 mm (stiffened hinges,
# the design simulation 4 calls for).
#
# Forces: the deformation part (10 % of the range, ±25 µm independent per actuator, as in simulation 3) needs a
# static feedforward far above the 0.2 N saturation on the standard model. Clipped at 0.2 N (variant saturated)
# most samples saturate; the clipped forces no longer balance on each mirror, the nearly free mirror pistons
# move and no step settles (even a ±2.5 µm deformation misses by micrometres when clipped). The study's Fig. 32
# meets the tolerance in the last 40 % of the step, so, as for simulation 3, its run did not clip the forces:
# the study's statements are checked on variant unclipped (controller.saturation: false), which settles within
# ±200 nm with the stiffened hinges and never settles with the baseline 6 Hz hinges.
name: sim05_rigid_deformation
title: "Simulation 5: rigid motions + deformation ±0.25 mm"
reference: "§11 simulation 5, Fig. 32"
model: {preset: standard, hinge: stiffened}
controller: {control_hz: 4000, attitude: true}
history: {kind: rigid_plus_deformation, amplitude_m: 2.5e-4, deformation_fraction: 0.1, steps: 8, seed: 5}
variants:
  unclipped: {controller.saturation: false}
  saturated: {controller.saturation: true}
  baseline_unclipped: {controller.saturation: false, model.hinge: baseline}
quick: {history.steps: 2}
checks:
  - claim: "the requested tolerances are satisfied in the last 40 % of the command step"
    source: "§11, Fig. 32"
    variant: unclipped
    metric: settle_fraction_max
    max: 0.6
  - claim: "±200 nm at the end of each step"
    source: "§11 (requirement)"
    variant: unclipped
    metric: max_error_end_nm
    max: 200
  - claim: "the ±25 µm deformation part needs forces beyond the 0.2 N saturation (as simulation 3; the study does not say)"
    source: "§11, Fig. 20-21 and 32"
    variant: unclipped
    metric: max_force_n
    min: 0.2
  - claim: "with forces clipped at 0.2 N: ±200 nm (the study does not say; our what-if)"
    source: "§11, Fig. 32; Table 3"
    variant: saturated
    metric: max_error_end_nm
    max: 200
  - claim: "rigid-motion transients need >= 20 Hz hinges: the baseline (6 Hz) hinges miss ±200 nm"
    source: "§11, Fig. 26; §3"
    variant: baseline_unclipped
    metric: max_error_end_nm
    min: 200
