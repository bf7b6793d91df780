# tcmpc-ibvs compare: the paper's Table 1 (IBVS, MPC, MPC1, MPC2 on raw features, five
# repeats each) plus TC-MPC without and with the Kalman filter, on three scenes.
# The first six variants fly the paper's formulation: the integrator prediction
# e(k+1) = e(k) + Ts L u(k), the moment-based visibility rows with the 40 x 110 px margin, no
# rate bound (control.mpc.model=integrator, state_set=visibility, tilt_prediction=false,
# du_max=0). "(held)" is the program's default controller: the vehicle's velocity lag in
# the prediction (model=velocity_lag), the corner rows with the predicted tilt, the rate
# bound and a 40 x 40 px margin, which hold the tag in view (docs/control.md).
#   build/bin/tcmpc-ibvs compare --config config/compare_paper.yaml --out runs/paper
# Every variant of a scenario is scored over the same window: the mission (gate traverse)
# is off and each run lasts `sim.duration`, so a variant that converges late is not scored
# over a shorter servo phase than one that converges early.
repeats: 5
camera_mode: render
variants:
  - {name: IBVS, controller: ibvs, kf: false}
  - {name: MPC, controller: mpc, kf: false, set: ["control.mpc.model=integrator"]}
  - {name: MPC1, controller: mpc1, kf: false, set: ["control.mpc.model=integrator", "control.mpc.du_max=[0,0,0,0]"]}
  - {name: MPC2, controller: mpc2, kf: false, set: ["control.mpc.model=integrator", "control.mpc.state_set=visibility", "control.mpc.tilt_prediction=false", "control.mpc.du_max=[0,0,0,0]", "control.mpc.visibility_margin_px=[40,110]"]}
  - {name: TC-MPC, controller: tcmpc, kf: false, set: ["control.mpc.model=integrator", "control.mpc.state_set=visibility", "control.mpc.tilt_prediction=false", "control.mpc.du_max=[0,0,0,0]", "control.mpc.visibility_margin_px=[40,110]"]}
  - {name: TC-MPC+KF, controller: tcmpc, kf: true, set: ["control.mpc.model=integrator", "control.mpc.state_set=visibility", "control.mpc.tilt_prediction=false", "control.mpc.du_max=[0,0,0,0]", "control.mpc.visibility_margin_px=[40,110]"]}
  - {name: MPC2 (held), controller: mpc2, kf: false}
  - {name: TC-MPC+KF (held), controller: tcmpc, kf: true}
scenarios:
  - name: nominal
    set: [mission.enabled=false, sim.duration=10]
  - name: dropout
    config: sim_gate_dropout.yaml
    set: [mission.enabled=false, sim.duration=10]
  - name: edge
    config: sim_gate_edge.yaml
    set: [mission.enabled=false, sim.duration=10]
