# Seed 001 brute-force reference: the same twin, the same measured reward (eq. 8-9) as
# arm3_td3_sim.yaml, but the gain vector of each trial comes from a fixed design instead of
# TD3 (gain_sweep): a Latin-square walk of an 8-value grid per joint (25..130 N m, 15 N m
# apart), 3 passes in shuffled order, one trial per gain vector. Every joint sees every grid
# value once per pass with different partner gains, so eq. 8's per-joint terms can be averaged
# over the partners (the separability that makes 24 trials enough instead of the 8^3 = 512 of
# the full grid; `exokit study seed001_td3` runs it per subject before TD3).
x-task: &task {start: [0.05, 0.05, 0.3], target: [0.6, 0.7, 1.4], onset: 0.4, move_time: 1.8,
               duration: 4.9}
x-bus: &bus {interface: exosim, channel: arm3}
x-k: &k {k_min: 25.0, k_max: 130.0, emg_max: 1.0, on_violation: clamp, deadband: 0.0}

session:
  name: arm3_sweep
  clock: sim
  base_rate: 250
  trials: {count: 24, duration: 4.9, rest: 1.5}   # 1.5 s rest: the arm returns to rest (1.2 s)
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
    plugin: gain_sweep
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
      values: [25.0, 40.0, 55.0, 70.0, 85.0, 100.0, 115.0, 130.0]
      design: latin
      passes: 3
      shuffle: true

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
