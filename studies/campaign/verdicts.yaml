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
    experiment: clipped
    hypothesis: >-
      The study reports these histories' forces beyond 0.2 N and does not claim the clipped case; with the
      forces clipped no step whose static force K̄ p exceeds 0.2 N can settle.
    result: >-
      From the campaign's result files: the ±25 µm history of simulation 3 needs a static force of
      {force_n_sim03_random_25um_saturated} N (command step {step_sim03_random_25um_saturated}); commands
      {scale_sim03_random_25um_saturated} times as large would fit. The chess-square pattern of simulation 6
      needs {force_n_sim06_chess_square_saturated} N (step {step_sim06_chess_square_saturated}; commands
      {scale_sim06_chess_square_saturated} times as large would fit).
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
    verdict: >-
      Model difference: our mirror's K̄ asks more force for the same random shapes than the study's did; the
      step that fails is the one whose static force exceeds 0.2 N, with the attitude loop on or off alike (the
      attitude loop is not the cause). The next-worst sim02 steps, saturated only in their transients, are not
      examined yet.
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
      Not examined yet: the secondary-mirror LOS of simulations 2 and 3 just outside their bounds; the cases
      that need the stiffened hinges (simulations 4 and 5: a campaign whose model folder holds only the
      baseline model leaves them n/a; candidates for simulation 5's settle fraction are the command shaping,
      which ends at half the step, and the petal ringing of simulations 3 and 7); the identification-noise
      cases of simulation 9 (the Table 2 gains above 4 kHz); the transient-saturated steps of simulation 2.
    result: ""
    verdict: >-
      These disagreements have no verdict yet; the campaign report lists them with this section.
