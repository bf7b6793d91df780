# tcmpc-ibvs compare: the robustness envelope (beyond the paper). Random starts drawn with
# a seeded generator from the ranges below (uniform), the same starts for every variant;
# the table gives each variant's success rate (settled below |e| = 0.1), the plot success
# against the start's lateral offset and yaw. Geometric camera with pixel noise and
# dropouts, so that 40 starts x 4 variants take about a minute.
#   build/bin/tcmpc-ibvs compare --config config/compare_envelope.yaml --out runs/envelope
camera_mode: geometric
envelope_seed: 2026
seeds: [1]
variants:
  - {name: IBVS, controller: ibvs, kf: false}
  - {name: MPC1, controller: mpc1, kf: false}
  - {name: MPC2, controller: mpc2, kf: false}
  - {name: TC-MPC+KF, controller: tcmpc, kf: true}
scenarios:
  - name: envelope
    type: envelope
    starts: 40
    # Every variant searches when the tag is not in view (mission.search_yaw_rate): without
    # it, 7 of these starts never show the tag and every variant fails them.
    set: [mission.enabled=false, sim.duration=12, mission.search_yaw_rate=0.5]
    ranges:
      distance: [1.8, 3.5]      # m in front of the tag
      lateral: [-0.8, 0.8]      # m, right +
      vertical: [-0.4, 0.4]     # m, down +
      yaw_deg: [-20, 20]        # deg
      pixel_noise: [0.3, 3.0]   # px
      dropout: [0.0, 0.6]       # long-run fraction of frames lost in bursts
