# config/sim_course.yaml under light that changes along the course (sim.light, one level per
# gate, linear between them; docs/course.md): full light at the first gate, 0.6 at the
# second, 1.3 at the third. The image's grey scales with the level where the vehicle is,
# so the bars' contrast with the ground and the sky changes from gate to gate:
#   tcmpc-ibvs simulate --config config/sim_course_light.yaml
#   tcmpc-ibvs simulate --config config/sim_course_light.yaml --target gate --set sim.gate.tag=false
sim:
  duration: 60.0
  course: [0.0,  0.0,  1.5,   0.0, 1.0,    # north, east, height (m), yaw (deg), opening (m)
           2.65, 3.90, 1.9,  60.0, 1.0,
           0.60, 8.15, 1.3, 120.0, 1.0]
  light: [1.0, 0.6, 1.3]  # light level at each gate (1: as without sim.light)
mission:
  search_yaw_rate: 0.3    # rad/s, as sim_course.yaml
