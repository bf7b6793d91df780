# A course of three gates at different positions, heights and yaws, flown in order: the
# mission acquires each gate (turning toward the side the course puts it on), servos on it,
# flies through it and moves on to the next; after the last it hovers. summary.json's
# `course` has the gates crossed, the lap time and each gate's miss (docs/course.md):
#   tcmpc-ibvs simulate --config config/sim_course.yaml
#   tcmpc-ibvs simulate --config config/sim_course.yaml --target gate --set sim.gate.tag=false
sim:
  duration: 60.0
  # A right-hand curve: each gate 4.5 m from where the last one is left and turned 60 deg
  # from it, so that the next gate is out of view while the camera servos on one (the gate
  # detector says "unsure" when two openings are in view apart) and the search finds it.
  course: [0.0,  0.0,  1.5,   0.0, 1.0,    # north, east, height (m), yaw (deg), opening (m)
           2.65, 3.90, 1.9,  60.0, 1.0,
           0.60, 8.15, 1.3, 120.0, 1.0]
mission:
  search_yaw_rate: 0.3    # rad/s: the next gate is out of view after each traverse (turning
                          # faster than 0.3 blurs the image past sim.render.blur_threshold_px)
