# tcmpc-ibvs compare: the tag against the gate detector (target.kind as a variant setting),
# TC-MPC with the Kalman filter, on the three-gate course (config/sim_course.yaml) and on
# the paper's gate scene with the mission flying through the gate. Results: docs/course.md.
#   tcmpc-ibvs compare --config config/compare_course.yaml --jobs 2 --out runs/compare_course
repeats: 3
camera_mode: render
variants:
  - {name: tag TC-MPC+KF, controller: tcmpc, kf: true}
  - {name: gate TC-MPC+KF, controller: tcmpc, kf: true, set: ["target.kind=gate", "sim.gate.tag=false"]}
scenarios:
  - name: course
    config: sim_course.yaml
  - name: gate
    set: [sim.duration=20]
