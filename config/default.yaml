# Built-in defaults of tcmpc-ibvs (every key, with units), as the program writes them.
# Regenerate with scripts/write-default-config.sh; config_test checks they agree.
camera:
  px: 615  # px
  py: 615  # px
  u0: 320  # px
  v0: 240  # px
  width: 640  # px
  height: 480  # px
  kdu: 0
  distortion: none
  k1: 0
  k2: 0
  k3: 0
  k4: 0
  p1: 0
  p2: 0
  calibration_file: ""
  calibration_name: Camera
  mount: forward
  mount_offset: [0.1, 0, 0]  # m
target:
  kind: apriltag
  tag_size: 0.3  # m
  desired_distance: 1  # m
  desired_offset: [0, 0]  # m
  tag_id: -1
  gate_size: 1  # m
  gate_frame: 0.08  # m
  gate_distance: 2.5  # m
features:
  model: visp
  virtual_camera: true
  plane: estimated
  plane_min_side_px: 30  # px
control:
  controller: tcmpc
  ts: 0.03333333333333333  # s
  ibvs:
    lambda: 0.6  # 1/s
    adaptive: false
    lambda_0: 1.2  # 1/s
    lambda_inf: 0.4  # 1/s
    lambda_slope: 10  # 1/s
  mpc:
    horizon: 10  # steps
    model: velocity_lag
    q: [10, 10, 10, 10]  # 1/m^2, 1/rad^2
    r: [1, 1, 1, 1]  # s^2/m^2, s^2/rad^2
    r_delta: [0, 0, 0, 0]  # s^2/m^2, s^2/rad^2
    du_max: [0.115, 0.115, 0.115, 0.3]  # m/s, m/s, m/s, rad/s per step
    u_max: [1, 1, 1, 1]  # m/s, m/s, m/s, rad/s
    u_min: [-1, -1, -1, -1]  # m/s, m/s, m/s, rad/s
    e_max: [0.8, 0.6, 3, 0.8]  # m, m, m, rad
    e_min: [-0.8, -0.6, -3, -0.8]  # m, m, m, rad
    state_set: corners
    tilt_prediction: true
    input_set: box
    visibility_margin_px: [40, 40]  # px
    eps_term: [0.5, 0.5, 1, 0.5]  # m, m, m, rad
    terminal_cost: dare
    soft_l1: 1000
    soft_l2: 1
    max_iterations: 500
    dare_max_iterations: 60
    dare_tolerance: 1e-14
limiter:
  max_speed: 1  # m/s
  max_yaw_rate: 1  # rad/s
kf:
  enabled: true
  model: input
  rate_time_s: 0.3  # s
  rate_std: [0.05, 0.05, 0.05, 0.1]  # m/s, m/s, m/s, rad/s
  velocity_lag_s: [0.57, 0.54, 0.38, 0.15]  # s, s, s, s
  velocity_noise_std: [0, 0, 0, 0]  # m/s, m/s, m/s, rad/s
  tracking_error: gauss_markov
  tracking_error_time_s: [1, 1, 1, 0.5]  # s, s, s, s
  tracking_error_std: [0.002, 0.002, 0.001, 0.0002]  # m/s, m/s, m/s, rad/s
  tracking_error_gain: [0.6, 0.5, 0.6, 0.05]
  motion_noise_fraction: 0.15
  adaptive_noise_time_s: 0.3  # s
  adaptive_noise_max: 5
  adaptive_noise_min: 0.01
  process_noise_std: [0.0001, 0.0001, 0.0001, 0.003]  # m/sqrt(s), m/sqrt(s), m/sqrt(s), rad/sqrt(s)
  measurement_noise: pixels
  pixel_noise_std: 0.025  # px
  pixel_noise_scale: [0.5, 0.9, 1.1, 1]
  detector_error_std: 0.045  # px
  detector_error_time_s: 0.3  # s
  measurement_noise_std: [0.01, 0.01, 0.02, 0.03]  # m, m, m, rad
  initial_std: [0.01, 0.01, 0.02, 0.03]  # m, m, m, rad
  latency_s: 0  # s
  latency: per_frame
  nis_gate: 80
  max_coast_s: 0.5  # s
metrics:
  convergence_threshold: 0.1
  oscillation_deadband: 0.01  # m/s, rad/s
sim:
  scenario: gate
  camera_mode: render
  dt: 0.005  # s
  duration: 20  # s
  seed: 1
  tag_height: 1.5  # m
  start_offset: [2.5, 0.5, 0.3]  # m
  start_yaw_deg: -20  # deg
  pixel_noise: 0.3  # px
  min_tag_px: 10  # px
  latency_frames: 0
  course: []
  light: []
  quad:
    vel_gain_xy: 1.8  # 1/s
    vel_gain_z: 2.5  # 1/s
    vel_i_xy: 0.4  # 1/s^2
    vel_i_z: 1  # 1/s^2
    max_accel_xy: 3  # m/s^2
    max_accel_z: 2  # m/s^2
    max_tilt_deg: 25  # deg
    tau_att: 0.1  # s
    tau_yaw: 0.15  # s
    drag: 0.05  # 1/s
  loss:
    dropout_rate: 0
    mean_burst: 0.2  # s
    max_burst: 0.5  # s
    occlusions: []  # s
    outlier_rate: 0
    outlier_px: 40  # px
  gate:
    opening_width: 1  # m
    opening_height: 1  # m
    frame: 0.08  # m
    depth: 0.08  # m
    tag_behind: 0.6  # m
    clearance: 0.15  # m
    tag: true
    rgb: [0.95, 0.45, 0.1]
  scene:
    walls: false
    room_depth: 5  # m
    room_width: 8  # m
    room_height: 4  # m
    distractors: 0
    textured_ground: false
    seed: 7
  render:
    noise_std: 2
    exposure_jitter: 0.03
    exposure_s: 0.008  # s
    blur_threshold_px: 1.5  # px
    max_blur_renders: 6
detection:
  family: tag36h11
  quad_decimate: 2
  roi_decimate: 0
  threads: 1
  refine_edges: true
  quad_sigma: 0.8  # px
  roi: true
  roi_margin: 0.6
  roi_min_px: 48  # px
mission:
  enabled: true
  threshold: 0.1
  hold_s: 1  # s
  traverse_speed: 0.5  # m/s
  traverse_distance: 0.7  # m
  gate_traverse_distance: 2.9  # m
  done_hover_s: 1.5  # s
  search_yaw_rate: 0  # rad/s
  search_after_s: 0.5  # s
  search_when_lost: false
px4:
  setpoint_frame: local_ned
  setpoint_rate_hz: 30  # Hz
  offboard_after_s: 1  # s
  link_timeout_s: 1  # s
  connect_timeout_s: 5  # s
  stale_command_s: 0.5  # s
  stop_hold_s: 0.5  # s
  command_retry_s: 1  # s
  command_attempts: 3
  sysid: 255
  compid: 190
  local_port: 0
