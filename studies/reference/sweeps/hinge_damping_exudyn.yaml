# Hinge dampers at the baseline hinge stiffness on the Exudyn FFRF system (connector parameters, no new FE run):
# a rotational damper of single-DOF damping ratio ζ, c = 2ζ√(kJ) (structure.hinge_damping_ratio), the same closed
# loops as `activemirror hinge-whatif --damping-ratio 0.2 0.5 1.0` (studies/whatif/hinge_sweep.py); §11 simulation 4,
# baseline variant, one 0.5 s command step of the ±0.5 mm rigid motions. Run with
#   activemirror sweep studies/reference/sweeps/hinge_damping_exudyn.yaml --out results/hinge_damping_exudyn
name: hinge_damping_exudyn
study: ../sim04_rigid_motions.yaml
variant: baseline_2hz
plant: exudyn
overrides: {model.preset: coarse, history.steps: 1, history.step_s: 0.5}
design:
  kind: grid
  parameters:
    structure.hinge_damping_ratio: [0.2, 0.5, 1.0]
metrics: [max_error_end_nm, settle_fraction_max, max_force_n, los_all_nm]
