# Study §11, simulation 9 (Fig. 40): the identification-noise comparison of Fig. 39 with the operating loop at
# 10 kHz and 3 sub-steps per command step ("to demonstrate the control capabilities we have set the control
# frequency to 10 KHz [...] using 3 sub-steps inside each main commanded position"). The K̄_I of each noise level
# 0-3 comes from the Fig. 39 sweep (activemirror.studies.identify.noise_study, static-response approach); the same
# random ±100 µm history then runs with each K̄_I at 10 kHz, the static feedforward updated 3 times per step (§8),
# commands and forces shaped over half a sub-step (activemirror.studies.campaign.noise_substeps). fig39_error_end_nm holds
# the 4 kHz precision of the same K̄_I for comparison.
# Gains: the study gives none for 10 kHz ("partly due to higher PD2 gains"). control.presets.mirror_preset's trend
# (the 4 kHz gains × 2.5) is unstable on the standard model (petal modes near 300-360 Hz, max|z| > 1: a limit cycle
# that the ±0.5 mm sensor range bounds), so `gains: stability` runs the Table 2 4 kHz
# K_P, K_Da, K_D2a × the largest s of 2.5, 2, 1.6, 1.28, 1 whose discrete closed loop (modes above
# stability_cutoff_hz residualized) is stable at s and at gain_margin × s; the chosen s, max|z| and the cut-off
# are in noise_study.json (operating_loop) and each level's metrics and notes. `gains: preset` runs the trend's
# gains; a loop unstable at the gains it would run is reported "unstable" and not simulated.
# On the standard model the search picks s = 1. Sub-stepping removes the K̄_I dependence (the eq. (68) floor) but
# not the dynamic error (a slow oscillation in the settled windows that grows over the steps), so the 200 nm
# checks do not hold there; the checks are the study's and stay as they are (docs/design/noise-substeps.md).
kind: identification_noise
name: sim09_identification_noise_10khz
title: "Simulation 9, Fig. 40: identification noise levels 0-3 at ±100 µm, 10 kHz and 3 sub-steps"
reference: "§11 simulation 9, Fig. 40"
model: {preset: standard}
options:
  levels: [0, 1, 2, 3]
  commands: 3000            # static-response commands of ±10 µm (identify defaults), as sim09_identification_noise
  reference_steps: 4
  precision_steps: 10       # random ±100 µm command steps of 0.5 s
  precision_amplitude_m: 1.0e-4
  seed: 2007
  control_hz: 10000         # §11: "set the control frequency to 10 KHz"
  substeps: 3               # §11: "using 3 sub-steps inside each main commanded position"
  gains: stability          # the 4 kHz gains × the largest stable s (above); "preset": mirror_preset(10000), unchecked
  stability_cutoff_hz: 400  # modes above it residualized in the eigenvalue check (covers the 297-360 Hz petal poles)
  gain_margin: 1.25         # the loop must also be stable at 1.25 × the gains that run
  # shaping_hz: 12          # default: half a sub-step (2 x 3 / 0.5 s); §11 gives none for Fig. 40
quick: {commands: 300, reference_steps: 2, precision_steps: 2}
checks:
  - claim: "the large control precision improvement [at 10 kHz with 3 sub-steps] (worst noise level 3 better than at 4 kHz)"
    source: "§11 simulation 9, Fig. 40 vs Fig. 39"
    variant: level_3
    metric: max_error_end_nm
    relation: "<"
    other: {metric: fig39_error_end_nm}
  - claim: "at the end of the commanded step the responses converge to the same solution in spite of different stiffness matrices (level 3 within 200 nm of level 0)"
    source: "§11 simulation 9, Fig. 40; §8 eq. (81)-(82)"
    variant: level_3
    metric: max_error_end_nm
    relation: "~"
    other: {variant: level_0}
    tolerance: 200
  - claim: "sub-stepping reaches ±200 nm even with the noisiest identified stiffness (level 3)"
    source: "§11 simulation 9, Fig. 40; §8"
    variant: level_3
    metric: max_error_end_nm
    max: 200
