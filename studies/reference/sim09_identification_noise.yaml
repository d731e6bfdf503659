# Study §11, simulation 9 (Fig. 39): the stiffness K̄_I identified by the static-response approach at the
# identification noise levels 0-3 (0: none; 1/2/3: 30/90/150 nm on position, 1/3/5e-5 N on force), then the
# same random ±100 µm history in closed loop (Table 2 at 4 kHz, level-1 noise) with each K̄_I
# (activemirror.studies.identify.noise_study). Not a closed-loop study config: `kind` makes the campaign run it
# through the identification package. The 10 kHz / 3-sub-step variant (Fig. 40) is
# sim09_identification_noise_10khz.yaml.
kind: identification_noise
name: sim09_identification_noise
title: "Simulation 9: identification noise levels 0-3 at ±100 µm"
reference: "§11 simulation 9, Fig. 39"
model: {preset: standard}
options:
  levels: [0, 1, 2, 3]
  commands: 3000            # static-response commands of ±10 µm (identify defaults)
  reference_steps: 4        # §9 reference run at constant command per level
  precision_steps: 10       # random ±100 µm command steps of 0.5 s
  precision_amplitude_m: 1.0e-4
  seed: 2007
quick: {commands: 300, reference_steps: 2, precision_steps: 2}
checks:
  - claim: "the identification noise degrades the control precision (level 3 worse than the noise-free level 0)"
    source: "§11 simulation 9, Fig. 39"
    variant: level_3
    metric: max_error_end_nm
    relation: ">"
    other: {variant: level_0}
  - claim: "the identified stiffness is poorer at higher noise (Frobenius error, level 3 above level 1)"
    source: "§11 simulation 9 (\"the relevant role of quantization errors and noises\")"
    variant: level_3
    metric: stiffness_frobenius_pct
    relation: ">"
    other: {variant: level_1}
