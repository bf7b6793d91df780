# config/sim_course.yaml flown faster: twice the speed limit, a faster traverse and a
# shorter hold before it (docs/course.md has its success and lap times):
#   tcmpc-ibvs simulate --config config/sim_course_fast.yaml
sim:
  duration: 60.0
  course: [0.0,  0.0,  1.5,   0.0, 1.0,    # north, east, height (m), yaw (deg), opening (m)
           2.65, 3.90, 1.9,  60.0, 1.0,
           0.60, 8.15, 1.3, 120.0, 1.0]
limiter:
  max_speed: 2.0          # m/s (default 1)
mission:
  search_yaw_rate: 0.3    # rad/s, as sim_course.yaml
  traverse_speed: 1.5     # m/s (default 0.5)
  hold_s: 0.3             # s (default 1)
