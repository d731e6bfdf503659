# Verdicts on the campaign's disagreements, read by the campaign report ("explained by" column) and by
# benchmarks/validate_campaign.py, which writes docs/validation/campaign.md: one section per entry (its id is the
# section's anchor), the numbers in {braces} filled from the experiment the page script reruns.
# kind: "defect fixed" (with its regression test), "defect detected" (the tool now warns), "model difference"
# (named and sized), "metric" (what the check measures is not what the statement is about), "what-if" (a row of
# ours the study does not claim), "open" (not examined yet).
verdicts:
  - id: slow-drift
    title: "Slow drift of short command steps"
    kind: defect detected
    rows: []
    experiment: drift
    hypothesis: >-
      With command steps much shorter than the study's 0.5 s, the incremental static feedforward of eq. (57),
      F2 = f̄ + K̄ (p_req − p̄), starts each step from the force and position averaged over the last 20 % of the
      previous one. Modes that have not settled by then enter f̄ − K̄ p̄, which is carried to the next step: a
      loop at the command rate that the sample-rate pole check cannot see (it takes the feedforward as an input).
    result: >-
      On the coarse model, Table 2 at 4 kHz, attitude loop off; medians of the end-of-step error over the first
      and the last 10 of {steps} steps of {step_s} s. New random ±1 µm shapes every step (noise on): incremental
      form {rand_inc_first_nm} nm, then {rand_inc_last_nm} nm (steady growth: {rand_inc_rate}); absolute form
      (eq. (56), nothing carried over) {rand_abs_first_nm} nm, then {rand_abs_last_nm} nm (growth:
      {rand_abs_rate}). One shape held, no noise: incremental {inc_first_nm} nm, then {inc_last_nm} nm (growth:
      {inc_rate}); absolute {abs_first_nm} nm, then {abs_last_nm} nm. The held shape with the study's 0.5 s
      steps, incremental: {study_first_nm} nm, then {study_last_nm} nm over {study_steps} steps (growth:
      {study_rate}). The linear loop's poles are stable and keep the structure's damping (the pole check is
      quiet), and the modal model's static flexibility equals K̄⁻¹ to rounding (see simulation 7 below), so
      neither the sample-rate loop nor a residual-flexibility mismatch is the cause.
    verdict: >-
      Not a code defect but a limit of eq. (57): it assumes each step has settled before its averaging window.
      The runner now warns when the end-of-step error grows steadily (studies.engine.runner.error_growth), naming
      longer command steps or controller.static_feedforward: absolute; tests/studies/test_campaign_drift.py
      checks the growth, the warning and both remedies.
  - id: sim08-settling
    title: "Simulation 8: the dynamic feedforward and the settle fraction"
    kind: metric
    rows:
      - {study: sim08_dynamic_feedforward, claim: "the dynamic feedforward improves the transient: earlier settling"}
    experiment: sim08
    hypothesis: >-
      Equal settle fractions with and without the dynamic feedforward suggest it is not applied; or the settle
      fraction, measured against the final command, is set by the command shaping profile, which both variants
      follow alike.
    result: >-
      Both variants of the sim08 file on the coarse model, every sample kept: the largest |F3| is {f3_with} N with
      the dynamic feedforward and {f3_without} N without, so it is applied; the RMS tracking error of the shaped
      request is {track_with_nm} nm with it and {track_without_nm} nm without. The shaped request itself stays
      within ±200 nm of the target only after {request_settle} of each step, and the settle fractions are
      {settle_with} (with) and {settle_without} (without): within {settle_gap} of the request's own.
    verdict: >-
      Not a defect: the settle fraction of a ±5 µm step is set by the command shaping profile (half the step),
      not by the feedforward; the statement of Fig. 38 is about the transient, which the tracking-error check of
      the same study reads (and agrees with).
  - id: attitude-null
    title: "Attitude: the null reference"
    kind: model difference
    rows:
      - {study: attitude, claim: "the attitude controller maintains the null reference"}
    experiment: attitude
    hypothesis: >-
      The study gives no number for the null reference; our excursion is the attitude PD's response to the
      angle and torque noise we assume (Table 1 gives none), not a drift.
    result: >-
      The null_angles variant on the coarse model: the largest |attitude| is {with_noise_urad} µrad with the
      assumed angle noise ({noise_std_urad} µrad standard deviation) and torque noise, {without_noise_urad} µrad
      with both off, and {rigid_urad} µrad with the attitude channel on the rigid rotations only (so the elastic
      modes play no part). Over {seeds} noise seeds the largest |attitude| is {seed_range_urad} µrad (median
      {seed_median_urad} µrad). The linear PD of eq. (48) on the rigid rotations with the same noise, from rest
      over the run's {samples} attitude samples (seeded Monte Carlo): median {mc_median_urad} µrad, 95 %
      {mc_p95_urad} µrad, 99 % {mc_p99_urad} µrad; its stationary standard deviation per axis (discrete
      Lyapunov equation) is {std_urad} µrad, reached only after the loop's slow pole (about 11 s).
    verdict: >-
      Model difference: the excursion is the PD's response to our assumed sensor noise, the run's seed a tail
      draw of it; without the noise the loop holds the null reference well within the check's 1 µrad, a bound
      that is ours, not the study's. The standard model's value is of the same size (its seed is the same).
  - id: sim07-ringing
    title: "Simulation 7: ±50 µm mode shapes and slow ringing"
    kind: model difference
    rows:
      - {study: sim07_mode_shapes, claim: "even at ±50 µm the requested precision"}
    experiment: sim07
    hypothesis: >-
      Candidates: K̄ inconsistent with the modal model's static flexibility (the static feedforward would then
      leave an eq. (68) error in proportion to the ±50 µm commands), or modes excited by each ±50 µm step that
      the loop damps only lightly, ringing beyond the 0.5 s step and carried into the next ones.
    result: >-
      On the coarse model K̄⁻¹ and the modal model's static flexibility X ω⁻² Xᵀ + D differ by {static_rel} of
      the largest term (experiments.static_consistency), so the static feedforward leaves no eq. (68) error. The
      second mode shape of the history held for {steps} steps of 0.5 s (no noise): the end-of-step error is
      {first_nm} nm after the first step, peaks at {peak_nm} nm, decays with a time constant of {decay_s} s and is
      within ±200 nm {below_step}; the error rings at about {ringing_hz} Hz. The campaign's sequence of a new
      shape every 0.5 s never lets that ringing decay.
    verdict: >-
      Model difference: the ±50 µm mode shapes excite our petal modes of a few hertz, which the Table 2 loop
      damps to a decay time of seconds; the study's statement holds once the response reaches steady state
      (several seconds here), not at the end of each 0.5 s step.
  - id: clipped-what-if
    title: "Clipped at 0.2 N: our what-if, beyond the saturation by design"
    kind: what-if
    rows:
      - {study: sim03_random_25um, claim: "with forces clipped at 0.2 N"}
      - {study: sim06_chess_square, claim: "with forces clipped at 0.2 N"}
      - {study: sim05_rigid_deformation, claim: "with forces clipped at 0.2 N"}
    experiment: clipped
    hypothesis: >-
      The study reports these histories' forces beyond 0.2 N and does not claim the clipped case; with the
      forces clipped no step whose static force K̄ p exceeds 0.2 N can settle.
    result: >-
      From the campaign's result files: the ±25 µm history of simulation 3 needs a static force of
      {force_n_sim03_random_25um_saturated} N (command step {step_sim03_random_25um_saturated}); commands
      {scale_sim03_random_25um_saturated} times as large would fit. The chess-square pattern of simulation 6
      needs {force_n_sim06_chess_square_saturated} N (step {step_sim06_chess_square_saturated}; commands
      {scale_sim06_chess_square_saturated} times as large would fit). The rigid motions and deformation of
      simulation 5 (stiffened hinges) need {force_n_sim05_rigid_deformation_saturated} N (step
      {step_sim05_rigid_deformation_saturated}; commands {scale_sim05_rigid_deformation_saturated} times as large
      would fit).
    verdict: >-
      Expected: these rows are our what-if, not the study's statements; the unclipped variants carry the
      study's statements.
  - id: sim03-ringing
    title: "Simulation 3: ±25 µm random shapes, transients carried from step to step"
    kind: model difference
    rows:
      - {study: sim03_random_25um, claim: "precision in the order of 30-80 nm"}
      - {study: sim03_random_25um, claim: "precision ±200 nm at the end of each step"}
    experiment: sim03
    hypothesis: >-
      As in simulation 7: the ±25 µm steps excite modes of a few hertz that have not decayed by the end of the
      0.5 s step, so the error grows over the first steps; the noise floor is a smaller part.
    result: >-
      The unclipped variant on the coarse model: {first_nm} nm after the first step, growing to {max_nm} nm (step
      {worst_step} of {steps}); with 2 s command steps the largest end-of-step error is {long_max_nm} nm, and
      with the noise and quantization off (0.5 s steps) {quiet_max_nm} nm.
    verdict: >-
      Model difference: our stand-in's slow petal modes ring longer than the study's 0.5 s step; with steps long
      enough for them to decay the precision is within ±200 nm (the study's 30–80 nm is of the order of our first
      step and of the noise floor).
  - id: static-force
    title: "Random ±2 µm shapes: a static force beyond the saturation"
    kind: model difference
    rows:
      - {study: sim02_random_2um, claim: "precision ±200 nm at the end of each step"}
      - {study: sim02_random_2um, claim: "bang-bang limit cycle"}
      - {study: sim02_random_2um, claim: "maximum force below the 0.2 N saturation"}
      - {study: attitude, claim: "with the satellite rotating, ±200 nm"}
    experiment: static_force
    hypothesis: >-
      The study's ±2 µm history stays below 0.2 N; on our stand-in mirror some random ±2 µm shapes need a static
      force K̄ p (eq. (56)) beyond the 0.2 N saturation at one actuator, so that step cannot settle, whatever the
      controller does.
    result: >-
      From the campaign's own result files (the check before each run, and the per-step metrics): the sim02
      history needs {force_n_sim02_random_2um} N in command step {step_sim02_random_2um} of
      {steps_sim02_random_2um}, the step with the largest end-of-step error, {error_nm_sim02_random_2um} nm
      (next worst: {worst_other_nm_sim02_random_2um} nm in step {worst_other_step_sim02_random_2um};
      {saturated_steps_sim02_random_2um} steps saturate in their transients, and the steps in which no force
      saturated meet ±200 nm, the check on max_error_unsaturated_nm). Commands {scale_sim02_random_2um} times as
      large would fit. The attitude study's ±2 µm history needs {force_n_attitude_loop_on} N in step
      {step_attitude_loop_on}, again its worst step: {error_nm_attitude_loop_on} nm with the attitude loop on and
      {error_nm_attitude_loop_off} nm with it off (next worst with it on: {worst_other_nm_attitude_loop_on} nm).
      The pre-run check names the peak step only; per step (experiments.step_static_forces on the sim02 result,
      K̄ p of each step's target with the feedforward's K̄), the steps whose static force exceeds 0.2 N are
      {over_steps}; in {over_settled} a force still saturates in the settled final 20 % of the step. The other
      steps need at most {below_force_n} N: {below_settled} of them saturates in the settled window, steps
      {transient_steps} saturate early in their transients only (last at {transient_last} of the step), and they
      all settle within {below_max_nm} nm.
    verdict: >-
      Model difference: our mirror's K̄ asks more force for the same random shapes than the study's did. Every
      sim02 step beyond ±200 nm is one whose static force exceeds 0.2 N (the least of them, {over_least_n} N,
      still settles to {over_min_nm} nm), with the attitude loop on or off alike (the attitude loop is not the
      cause); a saturation in the transient alone costs no precision.
  - id: sim05-settling
    title: "Simulation 5 on the stiffened hinges: when the step settles"
    kind: model difference
    rows:
      - {study: sim05_rigid_deformation, claim: "the requested tolerances are satisfied in the last 40 %"}
    experiment: sim05_tail
    hypothesis: >-
      Candidates: our stiffened hinges softer or stiffer than the study's (§11: petal modes "of at least 20 Hz");
      the ±25 µm deformation part of the commands (simulation 3 rings from step to step on the baseline hinges);
      the rigid part exciting the petal-hinge modes (§11: "the mirror response is not easily damped by the control
      system, especially on petals control points"); the noise; the attitude loop; the command shaping (§7: over
      half the step, "geometric filters, both at 4 Hz"); the closed-loop pole that sets the error after the
      shaped move; the reading of "tolerances satisfied".
    result: >-
      The stiffened standard model (activemirror model build --preset standard --hinge stiffened: petal-hinge modes
      {moved_hz} Hz, the spike's bending at {spike_hz} Hz). The campaign's simulation 5 (unclipped) settles at
      {sim05_settle_steps} of its steps (worst {sim05_settle_max}, step {sim05_worst_settle_step}); simulation
      4's ±0.5 mm rigid motions, twice the amplitude, at {sim04_settle_steps} (worst {sim04_settle_max}).
      Simulation 5 rerun on the same model (experiments.variant_metrics): with the deformation part at 1 % (nearly
      rigid motions only) {sim05_rigid_settle} ({sim05_rigid_error_nm} nm at the end of the worst step); with the
      noise and quantization off {sim05_quiet_settle} ({sim05_quiet_error_nm} nm); with 1 s command steps (the
      shaping over half of them) {sim05_long_settle} ({sim05_long_error_nm} nm). Simulation 3's ±25 µm shapes
      alone on this model: {sim03_stiff_settle} ({sim03_stiff_error_nm} nm). Simulation 4 with the six
      petal-hinge modes moved (experiments.moved_modes, static flexibility kept) to 20 Hz: {to_20_settle}; onto
      the spike's frequency: {to_spike_settle}.
      The error after the shaped move (experiments.shaped_move_tail on the modal engine, worst step
      {tail_step}, from the end of the shaped move at {tail_end} of the step): {tail_error_end_nm} nm at its
      start, almost all of it one damped oscillation (experiments.error_poles) at {tail_hz} Hz decaying at
      {tail_decay} per s (time constant {tail_tau_ms} ms, damping ratio {tail_zeta}), {tail_amp_nm} nm at the
      worst actuator; next the petal-hinge pole at {second_hz} Hz ({second_decay} per s, {second_amp_nm} nm). Its
      envelope alone falls within ±200 nm at {tail_predicted} of the step; with the rest the step settles at
      {tail_settle}, {tail_after_ms} ms after the shaped move. The closed loop's nearest pole
      (experiments.loop_poles, Table 2 at 4 kHz on the same modal model): {loop_hz} Hz, {loop_decay} per s
      ({loop_tau_ms} ms, damping ratio {loop_zeta}), the rigid piston of a petal (its 25 actuators' amplitudes
      with a relative spread of {loop_spread}, the central mirror's {loop_central_share} of the largest). One lumped
      mass per actuator on the same loop (experiments.lumped_mass_pole): our petal mirror's {mass_petal_kg} kg
      (its mass over its actuators) gives {lump_ours_hz} Hz, {lump_ours_decay} per s ({lump_ours_tau_ms} ms);
      Table 2's petal K_D2b, {kd2b_petal} kg, the lumped mass the study says its gains match, gives
      {lump_table_hz} Hz, {lump_table_decay} per s ({lump_table_tau_ms} ms). Other readings of "within ±200 nm"
      (experiments.settle_readings): the central mirror's actuators alone {reading_central}, the petals'
      {reading_petals}, the RMS over the actuators {reading_rms}, every actuator with its mirror's mean (piston)
      removed {reading_piston_removed}. With the attitude loop off: {noatt_settle}. The shaped move over 0.4 of
      the step: {shape40_settle}; over 0.35: {shape35_settle}; over 0.3: {shape30_settle} (after the move
      {shape40_after_ms}, {shape35_after_ms} and {shape30_after_ms} ms). The dynamic feedforward of eq. (59)
      with our mirrors' lumped masses as K_D2b ({mass_central_kg} and {mass_petal_kg} kg against Table 2's
      {kd2b_central} and {kd2b_petal}): {mass_ff_settle}; with the petals' K_Db also equal to K_Da ({kda} N·s/m
      against Table 2's {kdb_petal}, so the velocity feedback is cancelled during the move): {matched_ff_settle}
      ({matched_ff_after_ms} ms after the move).
    verdict: >-
      Model difference in the petal mirrors' rigid piston on the PD² loop, not in the hinges, the attitude loop,
      the noise or the metric's reading. The shaped move lasts half the step, as §7 sets it; what is left at its
      end is each petal's piston on its actuators, the closed-loop pole at {loop_hz} Hz with a time constant of
      {loop_tau_ms} ms, started from {tail_amp_nm} nm: it takes {tail_after_ms} ms, {tail_after_frac} of the step,
      to fall within ±200 nm. It starts that large because Table 2's lumped dynamic feedforward
      does not cancel our petals' motion during the move (K_D2b {kd2b_petal} kg against our {mass_petal_kg} kg
      per actuator, K_Db {kdb_petal} against K_Da {kda} N·s/m); matched to our mirrors the step settles at
      {matched_ff_settle}, within the study's 0.6, as it does with the shaped move over 0.35 of the step
      ({shape35_settle}). A petal mirror as light as Table 2's K_D2b implies would both be matched by that
      feedforward and ring out faster (one such mass on the loop: {lump_table_tau_ms} ms against
      {lump_ours_tau_ms} ms with ours); that is our reading of Table 2, the study's mirror masses are not given.
      Only readings of the tolerance that leave the petals' pistons out come below 0.6 (the central mirror alone
      {reading_central}, the pistons removed {reading_piston_removed}); the RMS over the actuators gives
      {reading_rms}.
  - id: sim04-los
    title: "Simulation 4: the secondary-mirror LOS during rigid-motion transients"
    kind: model difference
    rows:
      - {study: sim04_rigid_motions, claim: "LOS around 300 nm with peaks of about 600 nm"}
    experiment: stiffened
    hypothesis: >-
      The study explains its LOS by the petal-hinge modes at 20 Hz exciting the spike's mode "of about 20 Hz
      too". Ours lie apart (hinge modes from {hinge_hz} Hz, spike {spike_hz} Hz), so our spike would be excited
      less.
    result: >-
      The LOS projections of the campaign's simulation 4 (stiffened hinges, 2 Hz steps; experiments.los_extent):
      radius {sim04_radius_nm} nm, span {sim04_span_nm} nm, largest distance between two projections
      {sim04_diameter_nm} nm, per step {sim04_steps_nm} nm (the largest in step {sim04_worst_step}); most of the
      error at {sim04_peak_hz} Hz. With the six petal-hinge modes moved (experiments.moved_modes, static
      flexibility kept) onto the spike's bending frequency: {to_spike_los_nm} nm (most at {to_spike_peak_hz} Hz);
      to 20 Hz: {to_20_los_nm} nm (most at {to_20_peak_hz} Hz).
    verdict: >-
      Model difference, but not the one the study names: our LOS during the transients is mostly the structure's
      quasi-static response to the shaped rigid motions (at {sim04_peak_hz} Hz, far below the spike's
      {spike_hz} Hz), and hinge modes moved onto the spike or to the study's 20 Hz lower it instead of raising it
      ({to_spike_los_nm} and {to_20_los_nm} nm). The study's 300–600 nm is of the order of our
      {sim04_radius_nm} nm (extent {sim04_diameter_nm} nm); the factor between them is how strongly each
      structure carries the mirrors' reaction to the spike, which these experiments size but do not trace to one
      part. After the transient the LOS comes back below 200 nm, and with 0.25 Hz steps below 30 nm, as the
      study says (those checks agree).
  - id: los-floor
    title: "Simulation 2: the secondary-mirror LOS and its noise floor"
    kind: model difference
    rows:
      - {study: sim02_random_2um, claim: "secondary-mirror LOS displacements always below 10 nm"}
    experiment: los
    hypothesis: >-
      The LOS of small commands is a floor that the commands hardly change: the structure's response to the
      mirror's sensor and actuator noise and quantization (the study's values, §7) and to the attitude loop's
      assumed noise (Table 1 gives none).
    result: >-
      The LOS projections of the campaign's runs on the sensor plane (experiments.los_extent): simulation 1's
      single 1 µm step already reaches {sim01_radius_nm} nm (per step {sim01_steps_nm} nm, most of it at
      {sim01_peak_hz} Hz in the recorded samples); simulation 2: {sim02_radius_nm} nm (per step {sim02_steps_nm}
      nm, the largest in step {sim02_worst_step}, most at {sim02_peak_hz} Hz). Simulation 2 rerun on the standard
      model (experiments.variant_metrics) with the mirror's noise and quantization off: {sim02_quiet_nm} nm; with
      the attitude loop off: {sim02_no_attitude_nm} nm; with both off: {sim02_neither_nm} nm.
    verdict: >-
      Model difference: the commands themselves move our LOS by {sim02_quiet_nm} nm, within the study's 10 nm;
      the rest is the response of our structure to the mirror's noise and quantization, which the study specifies
      as we use them (the attitude loop's assumed noise adds little: {sim02_no_attitude_nm} nm without the loop).
      Our secondary-mirror support carries that broadband excitation more than the study's did, at
      {sim02_peak_hz} Hz in the recorded samples rather than at a command-related frequency.
  - id: sim03-los
    title: "Simulation 3: the secondary-mirror LOS range"
    kind: metric
    rows:
      - {study: sim03_random_25um, claim: "secondary-mirror LOS in a range of about 35 nm"}
    experiment: los
    hypothesis: >-
      The check reads the study's "range of about 35 nm" (Fig. 22-23) as the radius of the circle enclosing the
      projections (Fig. 23's red circle, the metric los_all_nm), between half and twice 35 nm; a range may be the
      extent of the projections instead, twice such a radius.
    result: >-
      The campaign's simulation 3 (unclipped; experiments.los_extent): radius {sim03_radius_nm} nm, span along
      the sensor axes {sim03_span_nm} nm, largest distance between two projections {sim03_diameter_nm} nm, most of
      the error at {sim03_peak_hz} Hz (the petal ringing of the sim03 section); per step {sim03_steps_nm} nm. With
      the noise and quantization off: {sim03_quiet_nm} nm.
    verdict: >-
      Metric: read as the extent of the projections, our {sim03_diameter_nm} nm is the study's "about 35 nm";
      read as the radius, as the check does, {sim03_radius_nm} nm lies just under the check's lower end (half of
      35 nm). The check stays as it is; the noise floor of simulation 2 (above) is part of both numbers.
  - id: sim09-10khz
    title: "Simulation 9 at 10 kHz with 3 sub-steps: the dynamic error of ±100 µm steps"
    kind: model difference
    rows:
      - {study: sim09_identification_noise_10khz, claim: "at the end of the commanded step the responses converge"}
      - {study: sim09_identification_noise_10khz, claim: "sub-stepping reaches ±200 nm"}
    experiment: sim09_10khz
    hypothesis: >-
      Level 0 (identified without noise) misses ±200 nm by nearly as much as level 3, so the cause is not the
      identified stiffness, which the sub-steps do remove (docs/design/noise-substeps.md). Candidates: the ringing
      of our slow petal-hinge modes under ±100 µm steps, as in simulations 3 and 7 at ±25 and ±50 µm (the study's
      Fig. 40 would then have stiffer hinges); other lightly damped modes that the fast shaping of the sub-steps
      excites (commands and forces shaped over half a sub-step, our reading: §11 gives no shaping for Fig. 40); the
      noise.
    result: >-
      The Fig. 40 operating loop (10 kHz, 3 sub-steps, the Table 2 4 kHz gains that its stability search picks on
      the standard model) with the model's own K̄ in the feedforward (no identification error), over simulation
      9's {steps} random ±100 µm steps (experiments.substep_precision): with the baseline hinges
      {base_first_nm} nm after the first step, {base_max_nm} nm at worst, {base_last_nm} nm after the last;
      without noise and quantization {base_quiet_max_nm} nm at worst; with the stiffened hinges
      {stiff_first_nm} nm, {stiff_max_nm} nm at worst, {stiff_last_nm} nm after the last.
      The Fig. 40 study itself on the stiffened model (the study's options; the search picks {stiff_scale} ×
      the Table 2 4 kHz gains, {stiff_stable}): noise levels 0 to 3 reach {level0_max_nm}, {level1_max_nm},
      {level2_max_nm} and {level3_max_nm} nm at worst ({level0_first_nm}, {level1_first_nm}, {level2_first_nm}
      and {level3_first_nm} nm after the first step), against {level0_fig39_nm}, {level1_fig39_nm},
      {level2_fig39_nm} and {level3_fig39_nm} nm with the same K̄_I at 4 kHz without sub-steps. The settled
      window (last 20 %) of the worst step of the loop with the model's K̄ (step {worst_step}, {worst_nm} nm;
      experiments.substep_residual, experiments.error_poles): most of the error at {ring_hz} Hz ({ring_amp_nm} nm
      at the worst actuator, decaying at {ring_decay} per s), then {others}; the window's mean (its static
      part) is at most {static_nm} nm. The operating loop's nearest closed-loop pole (experiments.loop_poles):
      {ring_loop_hz} Hz, {ring_loop_decay} per s ({ring_loop_tau_ms} ms, damping ratio {ring_loop_zeta}). The
      model's {damped_n} modes at {damped_band} Hz (at least {damped_share} of their kinetic energy in the
      mirrors: the petals' own modes) given a damping ratio of {damped_zeta} (experiments.damped_modes):
      {damped_max_nm} nm at worst ({damped_first_nm} nm after the first step). The loop shapes over half a
      sub-step ({fast_hz} Hz); without sub-steps the same 10 kHz loop gives {one_step_fast_max_nm} nm with that
      shaping and {one_step_study_max_nm} nm with the study's {one_step_study_hz} Hz (half the step, §7); three
      sub-steps with {three_study_hz} Hz shaping {three_study_max_nm} nm.
    verdict: >-
      Model difference, in two parts. On the baseline hinges the error is the ringing of our 6 Hz petal-hinge
      modes, not the identified stiffness nor the noise ({base_quiet_max_nm} nm without noise against
      {base_max_nm} nm with it). With the stiffened hinges ({stiff_max_nm} nm, {ratio} times less) it is the
      ringing of our petal mirrors' own modes near {ring_hz} Hz, which the colocated loop hardly damps (closed-loop
      damping ratio {ring_loop_zeta}, time constant {ring_loop_tau_ms} ms, longer than the step, so each step
      adds to the last), excited by ±100 µm moves shaped over 1/{fast_hz} s: with them damped to {damped_zeta}
      {damped_max_nm} nm remain (the other modes and the static part); the same loop without sub-steps meets ±200 nm with the study's half-step shaping
      ({one_step_study_max_nm} nm) but not with the sub-steps' {fast_hz} Hz ({one_step_fast_max_nm} nm), so the
      short shaping the sub-steps need, not their feedforward updates, makes the error. On the stiffened model the
      noise levels keep the study's trend (level 3 {level3_max_nm} nm against {level3_fig39_nm} nm at 4 kHz) but
      not its numbers: level 3 is {level_gap_nm} nm above level 0, and no level meets ±200 nm. Whether the
      study's petal mirrors have such modes, or a shaping that spares them, §11 does not say.
  - id: control-limit
    title: "The control-frequency limit (§7): the stability of our loop"
    kind: model difference
    rows: []
    experiment: control_limit
    hypothesis: >-
      §7 finds 2800 Hz the lowest control frequency meeting ±200 nm with 2 Hz command steps and 1600 Hz with 1 Hz
      steps, each a Table 2 column with its own gains and filters. Candidates for a difference with our search
      (`activemirror control-limit`, the trend of those columns, control.presets.mirror_preset): our damping (not
      likely: 0.005 on every mode, as the study's §4); our modes, whose stability sets the limit
      (docs/design/controller-design.md); the delay, §11's half sample with eq. (63)'s compensation (our reading)
      against the 2/ω_c that Table 2 lists for its columns.
    result: >-
      Trials of simulation 1's step on the standard model as the search runs them (experiments.limit_trial: at
      least 8 s, the preset's gains and filters at each frequency; "fails" with an error of tens of micrometres
      is a diverging loop): the study's columns, {study_2hz_hz} Hz with 2 Hz steps {study_2hz_nm}
      ({study_2hz_meets}) and {study_1hz_hz} Hz with 1 Hz steps {study_1hz_nm} ({study_1hz_meets}); above our
      loop's stability limit, {guide_2hz_hz} Hz with 2 Hz steps {guide_2hz_nm} ({guide_2hz_meets}) and with 1 Hz
      steps {guide_1hz_nm} ({guide_1hz_meets}); below it, 2 Hz steps at {at_2hz_hz} Hz {at_2hz_nm}
      ({at_2hz_meets}) and {below_2hz_hz} Hz {below_2hz_nm} ({below_2hz_meets}), 1 Hz steps at {at_1hz_hz} Hz
      {at_1hz_nm} ({at_1hz_meets}) and {below_1hz_hz} Hz {below_1hz_nm} ({below_1hz_meets}). With the longest
      delay the controller model takes (0.99 of a sample, without eq. (63); Table 2's 2/ω_c, two samples, is
      beyond it), 2 Hz steps: {late_2hz_hz} Hz {late_2hz_nm} ({late_2hz_meets}), {late_study_2hz_hz} Hz
      {late_study_2hz_nm} ({late_study_2hz_meets}).
    verdict: >-
      Model difference in the modes, and not lower on both rates: on our model the limit is the loop's stability
      (below it the trials diverge) with both command rates: between {at_2hz_hz} and {guide_2hz_hz} Hz with 2 Hz
      steps, between {study_1hz_hz} and {guide_1hz_hz} Hz with 1 Hz steps. So it is below the study's 2800 Hz with 2 Hz steps (Table 2's 2800 Hz column meets on our model) but
      above its 1600 Hz with 1 Hz steps (the 1600 Hz column, lower gains and 300 Hz filters, diverges on our
      model with 1 Hz steps). The study's limits depend on the command rate, as a settling requirement would;
      ours does not, since our structure's modes (those near 140 Hz, docs/design/controller-design.md) make
      the loop unstable below it whatever the rate. Neither the damping (the study's) nor the delay explains a
      lower limit of ours: a longer delay raises it, even past 2800 Hz with 0.99 of a sample uncompensated.
  - id: open
    title: "Not examined yet"
    kind: open
    rows:
      - {study: sim02_random_2um, claim: ""}
      - {study: sim03_random_25um, claim: ""}
      - {study: sim04_rigid_motions, claim: ""}
      - {study: sim05_rigid_deformation, claim: ""}
      - {study: sim06_chess_square, claim: ""}
      - {study: sim07_mode_shapes, claim: ""}
      - {study: sim09_identification_noise, claim: ""}
      - {study: sim09_identification_noise_10khz, claim: ""}
      - {study: attitude, claim: ""}
      - {study: sim08_dynamic_feedforward, claim: ""}
      - {study: sim01_step, claim: ""}
    hypothesis: >-
      A disagreement that no section above names: a statement whose value changed since the verdicts were
      written, or a new one.
    result: ""
    verdict: >-
      These disagreements have no verdict yet; the campaign report lists them with this section.
