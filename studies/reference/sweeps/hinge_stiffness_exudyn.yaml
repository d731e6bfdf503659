# Hinge stiffening on the Exudyn FFRF system as connector parameters (no new FE run): the petal hinges at the
# single-DOF frequency F, k = (2πF)²J (structure.hinge_hz), the same closed loops as
# `activemirror hinge-whatif --stiffness-hz 6 12 20 30` (studies/whatif/hinge_sweep.py) and the same history as the
# modal-engine sweep with the FE model rebuilt per point (hinge_stiffness_modal.yaml): §11 simulation 4, baseline
# variant, one 0.5 s command step of the ±0.5 mm rigid motions. The FFRF system runs far slower than the modal
# engine. Run with
#   activemirror sweep studies/reference/sweeps/hinge_stiffness_exudyn.yaml --out results/hinge_exudyn
name: hinge_stiffness_exudyn
study: ../sim04_rigid_motions.yaml
variant: baseline_2hz
plant: exudyn
overrides: {model.preset: coarse, history.steps: 1, history.step_s: 0.5}
design:
  kind: grid
  parameters:
    structure.hinge_hz: [6.0, 12.0, 20.0, 30.0]
metrics: [max_error_end_nm, settle_fraction_max, max_force_n, los_all_nm]
