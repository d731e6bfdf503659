# Study §11, simulation 8 (Fig. 38): the same responses with and without the dynamic feedforward terms. Forces
# not clipped (controller.saturation: false), so that the comparison is about the feedforward, not saturation.
name: sim08_dynamic_feedforward
title: "Simulation 8: with vs without dynamic feedforward"
reference: "§11 simulation 8, Fig. 38"
model: {preset: standard}
controller: {control_hz: 4000, attitude: true, saturation: false}
history: {kind: random, amplitude_m: 5.0e-6, steps: 6, seed: 8}
variants:
  with_dynamic: {controller.dynamic_feedforward: true}
  without_dynamic: {controller.dynamic_feedforward: false}
quick: {history.steps: 2}
checks:
  - claim: "the dynamic feedforward improves the transient: smaller tracking error of the shaped request"
    source: "§11, Fig. 38"
    variant: with_dynamic
    metric: tracking_rms_nm
    relation: "<"
    other: {variant: without_dynamic}
  - claim: "the dynamic feedforward improves the transient: earlier settling within ±200 nm"
    source: "§11, Fig. 38"
    variant: with_dynamic
    metric: settle_fraction_max
    relation: "<"
    other: {variant: without_dynamic}
