# Hinge stiffening on the modal engine, FE model rebuilt per point (`model build --petal-hinge-hz F`: a new
# MYSTRAN run each): the independent second method for the Exudyn connector what-if of
# `activemirror hinge-whatif --stiffness-hz 6 12 20 30` (studies/whatif/hinge_sweep.py), same history (§11 simulation 4,
# baseline variant, one 0.5 s command step of the ±0.5 mm rigid motions). Run with
#   activemirror sweep studies/reference/sweeps/hinge_stiffness_modal.yaml --out results/hinge_modal
name: hinge_stiffness_modal
study: ../sim04_rigid_motions.yaml
variant: baseline_2hz
overrides: {model.preset: coarse, history.steps: 1, history.step_s: 0.5}
design:
  kind: grid
  parameters:
    model.petal_hinge_hz: [6.0, 12.0, 20.0, 30.0]
metrics: [max_error_end_nm, settle_fraction_max, max_force_n, los_all_nm]
