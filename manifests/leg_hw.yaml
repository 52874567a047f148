# HARDWARE variant of leg_sim.yaml: only the transport (x-bus) differs; the sim section is
# ignored because no device uses a simulated transport.
# Seed 002 rig on the sim: a simulated walker (leg04, one of the online subjects) on a
# self-paced treadmill wearing a HEXO-like lower-limb exoskeleton (seed 002 sec. 3): hip and
# knee flexion/extension driven on both legs by EC 60 flat motors behind CiA 402 drives
# (CANopen, cyclic synchronous TORQUE: eq. 21's impedance law outputs a joint torque, so the
# drive closes only its current loop; the drive's 1024 CPT MILE encoder, x4 quadrature =
# 4096 counts per motor rev, gives the joint position), IMUs on the exo's thigh and shank
# links, joint torque sensors at hip and knee, and four load cells per shoe (the six-axis
# force sensors: see below); everything on one CAN bus at 1 Mbit/s, control at
# 100 Hz. Method (seed 002): heel strike from the shoe load cells -> ProMP reference per leg
# (eqs. 1-10) -> impedance control (eqs. 21-22; M 1, B 5, K 10) -> joint torques, bounded by
# the safety stage; gait_pibb per leg updates the ProMP once per gait step (strategy P-I,
# PP-I or PIP-I). PIP-I's HRI (eq. 12) comes from cuff torque sensors, the sim's stand-in for
# the HRI the paper's six-axis sensors perceive: a torque sensor per cuffed joint reading the
# cuffs' joint-space torque on the wearer (quantity interaction_torque).
# The three six-axis force sensors (can_ft_sensor at the back and in the shoes, quantity
# wrench) use the leg-range DBC exokit_ft6_leg (+-3000 N, +-300 N m): the exokit_ft6 DBC's
# +-60 N m moment range is exceeded in walking (the shoe's ground-reaction moment reaches
# ~100 N m at heel strike and push-off; the back carries the sum of both hip motors'
# reactions). Their wrenches are recorded; no component of seed 002 reads them. Their
# plausibility step is 10 % of the range per 10 ms frame (600 N, 60 N m): the sim's harsh heel
# strikes step the shoe's Fx by ~420 N and the back's My by ~35 N m in one frame.
x-bus: &bus {interface: socketcan, channel: can0, bitrate: 1000000}
# stuck_counts: the drive's "feedback stuck" check wants 200 increments (~0.3 mrad at the
# joint) of implied motion while the position repeats: a heel strike can stop and reverse a
# joint within one 10 ms frame, which the default (4) would call stuck
x-drive: &drive {gear_ratio: 50, counts_per_rev: 4096, stuck_counts: 200}
x-torque: &torque {min: -25.0, max: 25.0, rate: 500.0, safe: 0.0}
x-strategy: &strategy PIP-I
# a heel strike: the shoe's load through 250 N (~40 % of the body weight; a trailing toe's
# scuff at toe-off reaches ~150 N) after at least 0.2 s below 50 N
x-strike: &strike {strike_load: 250.0, swing_load: 50.0, min_swing: 0.2}
# eq. 22's dynamics compensation, of the exoskeleton (seed 002: "the dynamic model of the
# exoskeleton is required for this kind of impedance control"): the swing model (the exo's
# thigh and shank links hanging from the hip) and, while the shoe's load cells say stance
# (heel strike to toe off, the heel_strike filter's phase), the stance model (exo shank, exo
# thigh and the backpack frame upright above the pinned ankle; each leg carries the frame's
# share its shoe's load is of the wearer-and-exo weight). The exo's numbers are its
# datasheet's: links as uniform rods adjusted to the wearer's segments (seed 002's mean
# subject, 1.77 m: 0.434 and 0.435 m), the rotors' reflected inertia N²J = 810 g cm² x 50²
# (EC 60 flat, MODELS.md E1). The wearer's body mass (the subjects' mean, 67.7 kg) only
# splits the frame; `carries: wearer` instead models the wearer's segments too (Winter
# Table 4.1) and carries the body the shoe measures: docs/seed002.md says why it is off.
x-dynamics: &dynamics
  wearer: {body_mass: 67.7, height: 1.77}
  exo:
    thigh: {mass: 2.0, length: 0.434}
    shank: {mass: 1.2, length: 0.435}
    backpack: 6.0
    backpack_com: 0.15
    reflected: 0.2025
  # eq. 21's rates: q̇_d, q̈_d are the ProMP reference's own (promp_reference's rate outputs),
  # q̇ the drive's velocity (606C), q̈ its difference low-passed at 40 Hz (2nd-order
  # Butterworth, 7.3 ms delay): the lowest-delay filter of those measured (5, 20, 40, 45 Hz;
  # benchmarks/leg_impedance_terms.py, docs/seed002.md)
  acceleration_cutoff: 40.0

session:
  name: leg
  clock: auto        # sim while every device is simulated, realtime on hardware
  base_rate: 100
  trials: {count: 1, duration: 60.0}
  seed: 2

devices:
  hip_left:
    driver: canopen_cia402
    rate: 100
    transport: *bus
    params: {node_id: 1, <<: *drive}
    outputs: {position: hip_left.angle, velocity: hip_left.velocity}
    commands:
      torque: {signal: imp_left.hip, <<: *torque}
  knee_left:
    driver: canopen_cia402
    rate: 100
    transport: *bus
    params: {node_id: 2, <<: *drive}
    outputs: {position: knee_left.angle, velocity: knee_left.velocity}
    commands:
      torque: {signal: imp_left.knee, <<: *torque}
  hip_right:
    driver: canopen_cia402
    rate: 100
    transport: *bus
    params: {node_id: 3, <<: *drive}
    outputs: {position: hip_right.angle, velocity: hip_right.velocity}
    commands:
      torque: {signal: imp_right.hip, <<: *torque}
  knee_right:
    driver: canopen_cia402
    rate: 100
    transport: *bus
    params: {node_id: 4, <<: *drive}
    outputs: {position: knee_right.angle, velocity: knee_right.velocity}
    commands:
      torque: {signal: imp_right.knee, <<: *torque}
  # The sim's heel strikes are harsh (the foot lands at ~0.7 m/s): the exo shank's deceleration
  # (a few g) and the rotor's inertial torque jump within one 10 ms frame, so the torque
  # sensors (max_step, N m) and IMUs (max_step_fraction) get wider plausibility steps.
  hip_left_torque:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 0, max_step: 100.0}
    outputs: {torque: hip_left.joint_torque}
  knee_left_torque:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 1, max_step: 100.0}
    outputs: {torque: knee_left.joint_torque}
  hip_right_torque:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 2, max_step: 100.0}
    outputs: {torque: hip_right.joint_torque}
  knee_right_torque:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 3, max_step: 100.0}
    outputs: {torque: knee_right.joint_torque}
  hip_left_cuff:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 4, max_step: 100.0}
    outputs: {torque: hip_left.hri}
  knee_left_cuff:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 5, max_step: 100.0}
    outputs: {torque: knee_left.hri}
  hip_right_cuff:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 6, max_step: 100.0}
    outputs: {torque: hip_right.hri}
  knee_right_cuff:
    driver: can_torque_sensor
    rate: 100
    transport: *bus
    params: {id_offset: 7, max_step: 100.0}
    outputs: {torque: knee_right.hri}
  thigh_left_imu:
    driver: can_imu
    rate: 100
    transport: *bus
    params: {id_offset: 0, incl: [IMU_Incl.Roll], max_step_fraction: 0.5}
    outputs: {gyro: thigh_left.gyro, accel: thigh_left.accel, incl: thigh_left.angle}
  shank_left_imu:
    driver: can_imu
    rate: 100
    transport: *bus
    params: {id_offset: 3, incl: [IMU_Incl.Roll], max_step_fraction: 0.5}
    outputs: {gyro: shank_left.gyro, accel: shank_left.accel, incl: shank_left.angle}
  thigh_right_imu:
    driver: can_imu
    rate: 100
    transport: *bus
    params: {id_offset: 6, incl: [IMU_Incl.Roll], max_step_fraction: 0.5}
    outputs: {gyro: thigh_right.gyro, accel: thigh_right.accel, incl: thigh_right.angle}
  shank_right_imu:
    driver: can_imu
    rate: 100
    transport: *bus
    params: {id_offset: 9, incl: [IMU_Incl.Roll], max_step_fraction: 0.5}
    outputs: {gyro: shank_right.gyro, accel: shank_right.accel, incl: shank_right.angle}
  shoe_left:
    driver: can_shoe_load
    rate: 100
    transport: *bus
    params: {id_offset: 0}
    outputs: {cells: shoe_left.cells, total: shoe_left.load}
  shoe_right:
    driver: can_shoe_load
    rate: 100
    transport: *bus
    params: {id_offset: 1}
    outputs: {cells: shoe_right.cells, total: shoe_right.load}
  ft_back:
    driver: can_ft_sensor
    rate: 100
    transport: *bus
    params: {dbc: exokit_ft6_leg, id_offset: 0, max_step_fraction: 0.1}
    outputs: {wrench: back.wrench}
  ft_shoe_left:
    driver: can_ft_sensor
    rate: 100
    transport: *bus
    params: {dbc: exokit_ft6_leg, id_offset: 2, max_step_fraction: 0.1}
    outputs: {wrench: shoe_left.wrench}
  ft_shoe_right:
    driver: can_ft_sensor
    rate: 100
    transport: *bus
    params: {dbc: exokit_ft6_leg, id_offset: 4, max_step_fraction: 0.1}
    outputs: {wrench: shoe_right.wrench}

components:
  hs_left:
    plugin: heel_strike
    rate: 100
    inputs: {in: shoe_left.load}
    outputs: {out: left.heel_strike, stance: left.stance}
    params: *strike
  hs_right:
    plugin: heel_strike
    rate: 100
    inputs: {in: shoe_right.load}
    outputs: {out: right.heel_strike, stance: right.stance}
    params: *strike
  ref_left:
    plugin: promp_reference
    rate: 100
    inputs: {heel_strike: left.heel_strike}
    outputs: {hip: ref_left.hip, knee: ref_left.knee,
              hip_velocity: ref_left.hip_velocity, knee_velocity: ref_left.knee_velocity,
              hip_acceleration: ref_left.hip_acceleration,
              knee_acceleration: ref_left.knee_acceleration}
  ref_right:
    plugin: promp_reference
    rate: 100
    inputs: {heel_strike: right.heel_strike}
    outputs: {hip: ref_right.hip, knee: ref_right.knee,
              hip_velocity: ref_right.hip_velocity, knee_velocity: ref_right.knee_velocity,
              hip_acceleration: ref_right.hip_acceleration,
              knee_acceleration: ref_right.knee_acceleration}
  imp_left:
    plugin: gait_impedance
    rate: 100
    inputs: {desired_hip: ref_left.hip, desired_knee: ref_left.knee,
             hip: hip_left.angle, knee: knee_left.angle,
             stance: left.stance, load: shoe_left.load,
             hip_velocity: hip_left.velocity, knee_velocity: knee_left.velocity,
             desired_hip_velocity: ref_left.hip_velocity,
             desired_knee_velocity: ref_left.knee_velocity,
             desired_hip_acceleration: ref_left.hip_acceleration,
             desired_knee_acceleration: ref_left.knee_acceleration}
    outputs: {hip: imp_left.hip, knee: imp_left.knee}
    params: *dynamics
  imp_right:
    plugin: gait_impedance
    rate: 100
    inputs: {desired_hip: ref_right.hip, desired_knee: ref_right.knee,
             hip: hip_right.angle, knee: knee_right.angle,
             stance: right.stance, load: shoe_right.load,
             hip_velocity: hip_right.velocity, knee_velocity: knee_right.velocity,
             desired_hip_velocity: ref_right.hip_velocity,
             desired_knee_velocity: ref_right.knee_velocity,
             desired_hip_acceleration: ref_right.hip_acceleration,
             desired_knee_acceleration: ref_right.knee_acceleration}
    outputs: {hip: imp_right.hip, knee: imp_right.knee}
    params: *dynamics
  learn_left:
    plugin: gait_pibb
    rate: 100
    inputs: {heel_strike: left.heel_strike, hip: hip_left.angle, knee: knee_left.angle,
             hri_hip: hip_left.hri, hri_knee: knee_left.hri}
    outputs: {mismatch: learn_left.mismatch}
    params: {target: ref_left, strategy: *strategy}
  learn_right:
    plugin: gait_pibb
    rate: 100
    inputs: {heel_strike: right.heel_strike, hip: hip_right.angle, knee: knee_right.angle,
             hri_hip: hip_right.hri, hri_knee: knee_right.hri}
    outputs: {mismatch: learn_right.mismatch}
    params: {target: ref_right, strategy: *strategy}

safety:
  stale_after: 0.05

sim:
  world: leg
  params: {subject: leg04}
  twins:
    hip_left: {attach: {quantity: drive, motor: hip_left}}
    knee_left: {attach: {quantity: drive, motor: knee_left}}
    hip_right: {attach: {quantity: drive, motor: hip_right}}
    knee_right: {attach: {quantity: drive, motor: knee_right}}
    hip_left_torque: {attach: {quantity: torque_sensor, motor: hip_left}}
    knee_left_torque: {attach: {quantity: torque_sensor, motor: knee_left}}
    hip_right_torque: {attach: {quantity: torque_sensor, motor: hip_right}}
    knee_right_torque: {attach: {quantity: torque_sensor, motor: knee_right}}
    hip_left_cuff: {attach: {quantity: interaction_torque, joint: hip_left}}
    knee_left_cuff: {attach: {quantity: interaction_torque, joint: knee_left}}
    hip_right_cuff: {attach: {quantity: interaction_torque, joint: hip_right}}
    knee_right_cuff: {attach: {quantity: interaction_torque, joint: knee_right}}
    thigh_left_imu: {attach: {quantity: imu, link: thigh_left, distance: 0.2}, mount: [z, y, -x], fusion_tau: 1.0}
    shank_left_imu: {attach: {quantity: imu, link: shank_left, distance: 0.1}, mount: [z, y, -x], fusion_tau: 1.0}
    thigh_right_imu: {attach: {quantity: imu, link: thigh_right, distance: 0.2}, mount: [z, y, -x], fusion_tau: 1.0}
    shank_right_imu: {attach: {quantity: imu, link: shank_right, distance: 0.1}, mount: [z, y, -x], fusion_tau: 1.0}
    shoe_left: {attach: {quantity: shoe_load, side: left}}
    shoe_right: {attach: {quantity: shoe_load, side: right}}
    ft_back: {attach: {quantity: wrench, site: back}}
    ft_shoe_left: {attach: {quantity: wrench, site: shoe_left}}
    ft_shoe_right: {attach: {quantity: wrench, site: shoe_right}}
