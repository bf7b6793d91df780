# Second scenario (DESIGN section 2): a downward-looking camera over a tag on the ground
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
