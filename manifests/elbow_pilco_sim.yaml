# Seed 000 on the sim: PILCO learns an assistive strategy for a 1-DoF PAM elbow exoskeleton
# from 60 s of interaction with a simulated person (S1) who tracks the monitor's reference
# (1.3 -> 2.5 rad and back, twice in a 4 s trial) holding a 2.5 kg load.
#
# State x = [q, q̇, E_b, E_t] (encoder angle and velocity, filtered biceps/triceps EMG in mV),
# action u = PAM pressure in [0, 0.65] MPa, EMG-only saturating cost T = diag(0, 0, 0.2, 0.4),
# σ_c = 0.5; RBF policy with 10 basis functions (54 parameters); control period 0.2 s
# (`rate: 5` of the policy and the learner; the valve holds each command), horizon 4 s.
# Protocol (the learner's `protocol`): 5 system-identification trials (u ~ N(u_max
# |sin(0.5 π t)|, 0.05)), 10 learning trials (a model fit and a policy search after each,
# 300 points in all), then 10 test trials with the learned policy followed by 10 without
# assistance (`test_order: block`, as seed 000 describes it; `alternate` interleaves them):
# 35 trials of 4 s with 1 s rests.
# The policy's command passes seed 000's 10 Hz low-pass (`pressure_lowpass`, 1st order, at
# the 250 Hz low-level rate) before the safety stage clamps it to [0, 0.65] MPa.
#
# `offload: inline` keeps the sim session bit-reproducible for a seed; on a realtime clock
# say `offload: process` (learning then runs in a spawned worker during the rests, and a
# rest shorter than a learning step delays the new policy by a trial). `auto` reads
# session.clock of this file, not an `exokit run --clock` override.
# Variants: sim.params.load_mass 3.75 (heavy setup), task peak 2.8 (large amplitude, both
# x-task uses), learner cost weights / sigma_c (seed 000 Table 1); or run the study
# `exokit study seed000_pilco` (all subjects, setups and cost rows: studies/seed000_pilco.yaml).
# Results (JSON, PNG) go to learner.params.results_dir, relative to the working directory.
x-task: &task {peak: 2.5, start: 1.3, duration: 4.0, cycles: 2}
x-bus: &bus {interface: exosim, channel: elbow}

session:
  name: elbow_pilco
  clock: sim
  base_rate: 250
  trials: {count: 35, duration: 4.0, rest: 1.0}
  seed: 0

devices:
  encoder:
    driver: can_encoder
    rate: 250
    transport: *bus
    params: {counts_per_rev: 4000, offset: 1.3}  # homed at the start posture
    outputs: {angle: elbow.angle, velocity: elbow.velocity}
  biceps_adc:
    driver: can_emg_adc
    rate: 250
    transport: *bus
    params: {sample_rate: 1000, samples_per_step: 4, channels: [0], id_offset: 0}
    outputs: {emg: biceps.emg}
  triceps_adc:
    driver: can_emg_adc
    rate: 250
    transport: *bus
    params: {sample_rate: 1000, samples_per_step: 4, channels: [0], id_offset: 8}
    outputs: {emg: triceps.emg}
  cuff:
    driver: can_torque_sensor
    rate: 250
    transport: *bus
    outputs: {torque: cuff.torque}
  valve:
    driver: can_valve
    rate: 250
    transport: *bus
    outputs: {pressure: valve.pressure}
    commands:  # 0.65 MPa is the DMSP-20 hard cap (0.6 MPa rated, MODELS.md A1)
      pressure: {signal: assist.pressure_lp, min: 0.0, max: 0.65, safe: 0.0}

components:
  reference:
    plugin: task_reference
    rate: 250
    outputs: {elbow: reference.elbow}
    params: {task: elbow, params: *task}
  biceps_band:
    plugin: bandpass
    rate: 250
    inputs: {in: biceps.emg}
    outputs: {out: biceps.band}
    params: {low: 20.0, high: 450.0}
  biceps_env:  # rectified, 2nd-order Butterworth low-pass at 2 Hz (seed 000 Sec. 4.1)
    plugin: envelope
    rate: 250
    inputs: {in: biceps.band}
    outputs: {out: biceps.envelope}
    params: {cutoff: 2.0}
  triceps_band:
    plugin: bandpass
    rate: 250
    inputs: {in: triceps.emg}
    outputs: {out: triceps.band}
    params: {low: 20.0, high: 450.0}
  triceps_env:
    plugin: envelope
    rate: 250
    inputs: {in: triceps.band}
    outputs: {out: triceps.envelope}
    params: {cutoff: 2.0}
  policy:
    plugin: pilco_policy
    kind: controller
    rate: 5
    inputs: {angle: elbow.angle, velocity: elbow.velocity, biceps: biceps.envelope,
             triceps: triceps.envelope}
    outputs: {pressure: assist.pressure}
    params: {mode: explore, u_max: 0.65, explore_variance: 0.05}
  pressure_lp:  # "the input pressure was low-pass filtered with a cutoff of 10 Hz" (Sec. 4.1)
    plugin: pressure_lowpass
    rate: 250
    inputs: {in: assist.pressure}
    outputs: {out: assist.pressure_lp}
    params: {cutoff: 10.0}
  learner:
    plugin: pilco
    kind: learner
    rate: 5
    inputs: {angle: elbow.angle, velocity: elbow.velocity, biceps: biceps.envelope,
             triceps: triceps.envelope, action: assist.pressure, reference: reference.elbow}
    outputs: {cost: pilco.cost}
    params:
      target: policy
      protocol: {sysid_trials: 5, learning_trials: 10, test_trials: 10, test_order: block}
      cost: {weights: [0.2, 0.4], sigma_c: 0.5}
      state_scale: [1.0, 1.0, 1000.0, 1000.0]   # EMG envelope V -> mV
      u_max: 0.65
      horizon: 20
      # PILCO's budget is 150 line searches (the learner's default); 150 take 13-16 s CPU per
      # search on this shared 2-core machine at load 10-12 (BENCHMARKS.md, "PILCO's policy
      # search: the block's floor"), over the 10 s per-trial goal, so this sim manifest keeps
      # 20 (≈ 2 s): a stated deviation (see learner.py). With 150 a session costs ≈ 130 CPU-s
      # more (10 searches); say `--override components.learner.params.opt_max_iter=150`.
      opt_max_iter: 20
      offload: inline
      results_dir: results/elbow_pilco_sim

safety:
  stale_after: 0.05

sim:
  world: elbow
  params: {subject: S1, load_mass: 2.5, task: *task}
  twins:
    encoder: {attach: {quantity: exo_angle, joint: elbow}}
    biceps_adc: {attach: {quantity: emg, muscles: [biceps]}}
    triceps_adc: {attach: {quantity: emg, muscles: [triceps]}}
    cuff: {attach: {quantity: interaction_torque, joint: elbow}}
    valve: {attach: {quantity: pressure, muscle: flexor}}
