# Second scenario: a downward-looking camera over a tag on the ground
# (landing pad), where the paper's printed interaction matrix holds.
camera:
  mount: downward
  mount_offset: [0.0, 0.0, 0.05]   # m, body FRD
target:
  desired_distance: 1.0            # m above the tag
sim:
  scenario: landing
  start_offset: [0.4, -0.3, 2.2]   # m: forward, right, height above the tag
  start_yaw_deg: 25.0              # deg
control:
  mpc:
    # The visibility window (the default state set) makes TC-MPC oscillate over the pad
    # (measured: tag in view in 91.8 % of the servo frames, settling 4.8 s, against 100 %
    # and 2.8 s with the paper's box): with a downward camera both tilt axes shift the
    # image, and the window's soft rows switch on and off as the vehicle swings. Until
    # that is analysed, this scenario keeps the box.
    state_set: box
