# Gate approach with the tag near the top edge of the image (docs/results.md, visibility):
# 1.5 m ahead of the tag, 0.8 m right of it and 0.4 m below it, yawed 20 deg left. The
# tag's bearing is 28 deg left (yaw leaves it 8 deg left of the optical axis) and 15 deg
# up, so its top edge sits ~20 deg above the axis against a 21 deg half field of view
# (615 px, 480 rows). The first forward acceleration pitches the nose, and the real
# camera, down, which pushes the tag over the top edge: before the visibility constraint
# every controller lost it for 6-13 frames in the first 0.8 s. mpc2 and tcmpc
# (control.mpc.state_set: visibility) keep all four corners in the image. Compare:
#   tcmpc-ibvs simulate --config config/sim_gate_edge.yaml --controller mpc1 --no-kf
#   tcmpc-ibvs simulate --config config/sim_gate_edge.yaml --controller mpc2 --no-kf
sim:
  start_offset: [1.5, 0.8, 0.4]   # m: ahead of the tag, right, down (below the tag)
  start_yaw_deg: -20.0            # deg: negative = yawed left, towards the tag
