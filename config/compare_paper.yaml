# tcmpc-ibvs compare: the paper's Table 1 (IBVS, MPC, MPC1, MPC2 on raw features, five
# repeats each) plus TC-MPC without and with the Kalman filter, on three scenes. The
# "(lag)" variants plan with the vehicle's velocity lag in the prediction
# (control.mpc.model=velocity_lag, docs/control.md); the others with the paper's integrator.
#   build/bin/tcmpc-ibvs compare --config config/compare_paper.yaml --out runs/paper
# Every variant of a scenario is scored over the same window: the mission (gate traverse)
# is off and each run lasts `sim.duration`, so a variant that converges late is not scored
# over a shorter servo phase than one that converges early.
repeats: 5
camera_mode: render
variants:
  - {name: IBVS, controller: ibvs, kf: false}
  - {name: MPC, controller: mpc, kf: false}
  - {name: MPC1, controller: mpc1, kf: false}
  - {name: MPC2, controller: mpc2, kf: false}
  - {name: TC-MPC, controller: tcmpc, kf: false}
  - {name: TC-MPC+KF, controller: tcmpc, kf: true}
  - {name: MPC2 (lag), controller: mpc2, kf: false, set: [control.mpc.model=velocity_lag]}
  - {name: TC-MPC+KF (lag), controller: tcmpc, kf: true, set: [control.mpc.model=velocity_lag]}
scenarios:
  - name: nominal
    set: [mission.enabled=false, sim.duration=10]
  - name: dropout
    config: sim_gate_dropout.yaml
    set: [mission.enabled=false, sim.duration=10]
  - name: edge
    config: sim_gate_edge.yaml
    set: [mission.enabled=false, sim.duration=10]
