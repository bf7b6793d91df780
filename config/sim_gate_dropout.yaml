# Gate approach with degraded detections: about 30 % of frames lost in bursts of up to
# 0.5 s (Gilbert-Elliott chain), one 0.4 s occlusion, and a few outlier detections (one
# corner displaced by 40 px); results in docs/results.md. Compare:
#   tcmpc-ibvs simulate --config config/sim_gate_dropout.yaml --controller tcmpc --kf
#   tcmpc-ibvs simulate --config config/sim_gate_dropout.yaml --controller tcmpc --no-kf
sim:
  pixel_noise: 0.5        # px
  loss:
    dropout_rate: 0.3     # long-run fraction of frames in a dropout burst
    mean_burst: 0.25      # s
    max_burst: 0.5        # s
    occlusions: [6.0, 6.4]  # s: [t0, t1] pairs
    outlier_rate: 0.03    # per detected frame
    outlier_px: 40.0      # px
kf:
  # Coast through the longest burst (0.5 s) with a frame to spare; a burst that meets the
  # occlusion still exceeds it, and then the command is hover until the tag is back.
  max_coast_s: 0.6        # s
