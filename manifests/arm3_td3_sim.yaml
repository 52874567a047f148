# Seed 001 on the sim: TD3 learns the EMG-proportional assistive gain of each joint of a
# 3-DoF soft arm exoskeleton (shoulder AA, shoulder FE, elbow FE), one gain vector per trial.
# A simulated person (S1) moves a 4 kg weight from rest to a mid-range target (min-jerk,
# ~4.9 s trials; seed 001 sec. IV-B). T_i = K_i EMG_n,i (eq. 7) per joint: medial deltoid ->
# shoulder AA, anterior deltoid -> shoulder FE, biceps -> elbow FE; EMG_n is the rectified
# 8 Hz 2nd-order Butterworth envelope (sec. IV-A) over the MVC envelope. The reward is eq.
# 8-9 from the encoders and EMG_n of each trial. Gains are explored over 25-130 N m; a gain
# outside [K_min, K_max] never reaches the valves (bounded_emg_assist clamps it and emits a
# param_limit event; its torque is bounded by K_max x emg_max; the valves' pressure limits
# are the safety stage's). Every device is a real driver on the exosim CAN bus.
x-task: &task {start: [0.05, 0.05, 0.3], target: [0.6, 0.7, 1.4], onset: 0.4, move_time: 1.8,
               duration: 4.9}
x-bus: &bus {interface: exosim, channel: arm3}
x-k: &k {k_min: 25.0, k_max: 130.0, emg_max: 1.0, on_violation: clamp, deadband: 0.0}

session:
  name: arm3_td3
  clock: sim
  base_rate: 250
  trials: {count: 30, duration: 4.9, rest: 1.5}   # 1.5 s rest: the arm returns to rest (1.2 s)
  # Before the trials: an MVC trial per measured muscle (cued maximal contraction, 3 s, then
  # 1 s rest); each mvc_normalize takes its MVC from its muscle's step (issue 12).
  calibration:
    - {kind: mvc, muscle: medial_deltoid, duration: 3.0, rest: 1.0}
    - {kind: mvc, muscle: anterior_deltoid, duration: 3.0, rest: 1.0}
    - {kind: mvc, muscle: biceps, duration: 3.0, rest: 1.0}
  seed: 0

devices:
  enc_aa:
    driver: can_encoder
    rate: 250
    transport: *bus
    params: {counts_per_rev: 4000, offset: 0.05, id_offset: 0}   # HEDM-5500: 1000 CPR x 4
    outputs: {angle: shoulder_aa.angle, velocity: shoulder_aa.velocity}
  enc_sfe:
    driver: can_encoder
    rate: 250
    transport: *bus
    params: {counts_per_rev: 4000, offset: 0.05, id_offset: 1}
    outputs: {angle: shoulder_fe.angle, velocity: shoulder_fe.velocity}
  enc_efe:
    driver: can_encoder
    rate: 250
    transport: *bus
    params: {counts_per_rev: 4000, offset: 0.3, id_offset: 2}
    outputs: {angle: elbow_fe.angle, velocity: elbow_fe.velocity}
  adc_md:
    driver: can_emg_adc
    rate: 250
    transport: *bus
    params: {sample_rate: 1000, samples_per_step: 4, channels: [0], id_offset: 0}
    outputs: {emg: medial_deltoid.emg}
  adc_ad:
    driver: can_emg_adc
    rate: 250
    transport: *bus
    params: {sample_rate: 1000, samples_per_step: 4, channels: [0], id_offset: 1}
    outputs: {emg: anterior_deltoid.emg}
  adc_bi:
    driver: can_emg_adc
    rate: 250
    transport: *bus
    params: {sample_rate: 1000, samples_per_step: 4, channels: [0], id_offset: 2}
    outputs: {emg: biceps.emg}
  valve_aa:
    driver: can_valve
    rate: 250
    transport: *bus
    params: {id_offset: 0}
    outputs: {pressure: shoulder_aa.pressure}
    commands:
      pressure: {signal: pam_aa.pressure, min: 0.0, max: 0.6, rate: 5.0, safe: 0.0}
  valve_sfe:
    driver: can_valve
    rate: 250
    transport: *bus
    params: {id_offset: 2}
    outputs: {pressure: shoulder_fe.pressure}
    commands:
      pressure: {signal: pam_sfe.pressure, min: 0.0, max: 0.6, rate: 5.0, safe: 0.0}
  valve_efe:
    driver: can_valve
    rate: 250
    transport: *bus
    params: {id_offset: 4}
    outputs: {pressure: elbow_fe.pressure}
    commands:
      pressure: {signal: pam_efe.pressure, min: 0.0, max: 0.6, rate: 5.0, safe: 0.0}

components:
  reference:
    plugin: task_reference
    rate: 250
    outputs: {shoulder_abduction: ref.shoulder_aa, shoulder_flexion: ref.shoulder_fe,
              elbow: ref.elbow_fe}
    params: {task: arm3, params: *task}
  env_md:
    plugin: envelope
    rate: 250
    inputs: {in: medial_deltoid.emg}
    outputs: {out: medial_deltoid.envelope}
    params: {cutoff: 8.0, order: 2}
  env_ad:
    plugin: envelope
    rate: 250
    inputs: {in: anterior_deltoid.emg}
    outputs: {out: anterior_deltoid.envelope}
    params: {cutoff: 8.0, order: 2}
  env_bi:
    plugin: envelope
    rate: 250
    inputs: {in: biceps.emg}
    outputs: {out: biceps.envelope}
    params: {cutoff: 8.0, order: 2}
  # MVC envelope (V) of each muscle: the maximum envelope of its mvc calibration step
  # (calibrate_on); 4.0e-4 V (a nominal 0.5 mV RMS at MVC) only until that step ends.
  norm_md:
    plugin: mvc_normalize
    rate: 250
    inputs: {in: medial_deltoid.envelope}
    outputs: {out: medial_deltoid.emg_n}
    params: {mvc: 4.0e-4, calibrate_on: medial_deltoid}
  norm_ad:
    plugin: mvc_normalize
    rate: 250
    inputs: {in: anterior_deltoid.envelope}
    outputs: {out: anterior_deltoid.emg_n}
    params: {mvc: 4.0e-4, calibrate_on: anterior_deltoid}
  norm_bi:
    plugin: mvc_normalize
    rate: 250
    inputs: {in: biceps.envelope}
    outputs: {out: biceps.emg_n}
    params: {mvc: 4.0e-4, calibrate_on: biceps}
  assist_aa:
    plugin: bounded_emg_assist
    rate: 250
    inputs: {emg: medial_deltoid.emg_n}
    outputs: {out: assist_aa.torque}
    params: {<<: *k, gain: 77.5}
  assist_sfe:
    plugin: bounded_emg_assist
    rate: 250
    inputs: {emg: anterior_deltoid.emg_n}
    outputs: {out: assist_sfe.torque}
    params: {<<: *k, gain: 77.5}
  assist_efe:
    plugin: bounded_emg_assist
    rate: 250
    inputs: {emg: biceps.emg_n}
    outputs: {out: assist_efe.torque}
    params: {<<: *k, gain: 77.5}
  # Pulley geometry of exokit_sim.rig_arm3's PAM mounts: shoulder L0 0.40 m on r 0.040 m,
  # elbow L0 0.30 m on r 0.030 m, both at rest length at 0.5 rad.
  pam_aa:
    plugin: pam_torque_command
    rate: 250
    inputs: {torque: assist_aa.torque, angle: shoulder_aa.angle}
    outputs: {out: pam_aa.pressure}
    params: {radius: 0.040, rest_length: 0.40, slack_angle: 0.5}
  pam_sfe:
    plugin: pam_torque_command
    rate: 250
    inputs: {torque: assist_sfe.torque, angle: shoulder_fe.angle}
    outputs: {out: pam_sfe.pressure}
    params: {radius: 0.040, rest_length: 0.40, slack_angle: 0.5}
  pam_efe:
    plugin: pam_torque_command
    rate: 250
    inputs: {torque: assist_efe.torque, angle: elbow_fe.angle}
    outputs: {out: pam_efe.pressure}
    params: {radius: 0.030, rest_length: 0.30, slack_angle: 0.5}
  learner:
    plugin: td3
    kind: learner
    rate: 25
    inputs: {angle_shoulder_aa: shoulder_aa.angle, emg_shoulder_aa: medial_deltoid.emg_n,
             ref_shoulder_aa: ref.shoulder_aa,
             angle_shoulder_fe: shoulder_fe.angle, emg_shoulder_fe: anterior_deltoid.emg_n,
             ref_shoulder_fe: ref.shoulder_fe,
             angle_elbow_fe: elbow_fe.angle, emg_elbow_fe: biceps.emg_n,
             ref_elbow_fe: ref.elbow_fe}
    params:
      joints:
        - {name: shoulder_aa, target: assist_aa}
        - {name: shoulder_fe, target: assist_sfe}
        - {name: elbow_fe, target: assist_efe}
      k_min: 25.0
      k_max: 130.0
      # eq. 9 where seed 001 applies it: the agent may *suggest* gains outside [K_min, K_max]
      # (sec. III-A); those are penalised by P and clamped before they reach the assist
      # controllers. The box is the thresholds widened by 10 % of their range each side.
      action_low: 14.5
      action_high: 140.5
      # mu, lambda, P by the rule fixed before the results (exokit_plugins.td3.weights.
      # equal_range_weights): on a pilot subject not in the study (SimPopulation().draw(14001,
      # "pilot"), session seed 14001), the 24-trial sweep of arm3_sweep_sim.yaml with its MVC
      # trials (`python -m exokit_plugins.td3.pilot`); each term of eq. 8 summed over the
      # joints spans 1 over the gain range. Re-derived on the wearer with the shoulder model
      # (s12b; MVC envelopes 6.51, 4.93, 6.69e-4 V): spans of mean e^2 (0.0116, 0.0041,
      # 0.1716) rad^2 -> mu = 5.336 rad^-2, of mean EMG_n^4 (0.0288, 0.0148, 0.0292) ->
      # lambda = 13.74; P = 10 x the span = 10. (Before it, on e5ac8db's wearer, pilot MVC
      # envelope 2.34e-4 V: mu = 17.84, lambda = 4.848.)
      reward: {mu: 5.336, lam: 13.74, penalty: 10.0, overshoot: rad}
      # warm-up: 5 uniform-random trials = one seed-001 episode (~25 s of the person's
      # effort); then 64 updates per trial on one torch thread (TD3Config defaults)
      td3: {warmup_steps: 5, updates_per_step: 64, num_threads: 1}
      episode_trials: 5   # seed 001 sec. IV-B: episodes of 5 trials; done at each 5th trial
      factored: false     # true: one TD3 per joint on its own eq. 8 term (see the report)

safety:
  stale_after: 0.05

sinks:
  outcome:
    plugin: task_outcome
    rate: 25
    inputs: {ref_shoulder_aa: ref.shoulder_aa, angle_shoulder_aa: shoulder_aa.angle,
             ref_shoulder_fe: ref.shoulder_fe, angle_shoulder_fe: shoulder_fe.angle,
             ref_elbow_fe: ref.elbow_fe, angle_elbow_fe: elbow_fe.angle,
             emg_medial_deltoid: medial_deltoid.emg_n,
             emg_anterior_deltoid: anterior_deltoid.emg_n, emg_biceps: biceps.emg_n}
    params: {joints: [shoulder_aa, shoulder_fe, elbow_fe],
             muscles: [medial_deltoid, anterior_deltoid, biceps]}

sim:
  world: arm3
  params: {subject: S1, weight: 4.0, task: *task}
  twins:
    enc_aa: {attach: {quantity: exo_angle, joint: shoulder_aa}}
    enc_sfe: {attach: {quantity: exo_angle, joint: shoulder_fe}}
    enc_efe: {attach: {quantity: exo_angle, joint: elbow_fe}}
    adc_md: {attach: {quantity: emg, muscles: [medial_deltoid]}}
    adc_ad: {attach: {quantity: emg, muscles: [anterior_deltoid]}}
    adc_bi: {attach: {quantity: emg, muscles: [biceps]}}
    valve_aa: {attach: {quantity: pressure, muscle: shoulder_aa}}
    valve_sfe: {attach: {quantity: pressure, muscle: shoulder_fe}}
    valve_efe: {attach: {quantity: pressure, muscle: elbow_fe}}
