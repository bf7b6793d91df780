# tcmpc-ibvs compare: config/compare_paper.yaml with every variant's gains tuned.
# Written by scripts/tune.py (run it again rather than editing):
#   /usr/bin/python3 scripts/tune.py --jobs 2
# This file joins two of its searches with the same rule, grid and training starts: the six
# paper-formulation variants at 02c2022 (their flights set the paper's formulation
# explicitly and are unchanged since), the two "(held)" variants (the default controller)
# with `--variant 'MPC2 (held)' --variant 'TC-MPC+KF (held)'` at the default change.
# The rule, the same for every variant: on 20 training starts
# (config/compare_envelope.yaml's generator and scene, one start from each envelope_seed
# 101..120, geometric camera), the grid point with the most settled starts, then the
# lowest mean settling time + 5 s x mean RMSE_joint generated (over the settled starts),
# then the one nearest the default gains. The grid: IBVS lambda = default x 0.5, 0.75, 1,
# 1.5, 2, 3, 4; the MPCs Q = default x 0.1, 0.2, 0.5, 1, 2, 5 and R_delta = 0, 3, 30 (R at
# its default: only Q/R matters). Evaluated on the paper's scenes:
#   build/bin/tcmpc-ibvs compare --config config/compare_tuned.yaml --jobs 2 --out runs/tuned
# Training result per variant (settled starts, mean settling s, RMSE_joint generated):
#   IBVS lambda0.9: 20/20 settled, 3.355 s, 0.7653
#   MPC q5 rd3: 20/20 settled, 3.798 s, 0.7700
#   MPC1 q5 rd0: 20/20 settled, 3.687 s, 0.6918
#   MPC2 q5 rd0: 20/20 settled, 3.790 s, 0.7041
#   TC-MPC q1 rd0: 20/20 settled, 3.748 s, 0.7354
#   TC-MPC+KF q1 rd0: 20/20 settled, 3.602 s, 0.7154
#   MPC2 (held) q20 rd0: 20/20 settled, 3.470 s, 0.7011
#   TC-MPC+KF (held) q5 rd3: 20/20 settled, 2.682 s, 0.7261
repeats: 5
camera_mode: render
variants:
  - {name: IBVS, controller: ibvs, kf: false, set: ["control.ibvs.lambda=0.9"]}
  - {name: MPC, controller: mpc, kf: false, set: ["control.mpc.model=integrator", "control.mpc.q=[5,5,5,5]", "control.mpc.r_delta=[3,3,3,3]"]}
  - {name: MPC1, controller: mpc1, kf: false, set: ["control.mpc.model=integrator", "control.mpc.du_max=[0,0,0,0]", "control.mpc.q=[5,5,5,5]", "control.mpc.r_delta=[0,0,0,0]"]}
  - {name: MPC2, controller: mpc2, kf: false, set: ["control.mpc.model=integrator", "control.mpc.state_set=visibility", "control.mpc.tilt_prediction=false", "control.mpc.du_max=[0,0,0,0]", "control.mpc.visibility_margin_px=[40,110]", "control.mpc.q=[5,5,5,5]", "control.mpc.r_delta=[0,0,0,0]"]}
  - {name: TC-MPC, controller: tcmpc, kf: false, set: ["control.mpc.model=integrator", "control.mpc.state_set=visibility", "control.mpc.tilt_prediction=false", "control.mpc.du_max=[0,0,0,0]", "control.mpc.visibility_margin_px=[40,110]", "control.mpc.q=[1,1,1,1]", "control.mpc.r_delta=[0,0,0,0]"]}
  - {name: TC-MPC+KF, controller: tcmpc, kf: true, set: ["control.mpc.model=integrator", "control.mpc.state_set=visibility", "control.mpc.tilt_prediction=false", "control.mpc.du_max=[0,0,0,0]", "control.mpc.visibility_margin_px=[40,110]", "control.mpc.q=[1,1,1,1]", "control.mpc.r_delta=[0,0,0,0]"]}
  - {name: MPC2 (held), controller: mpc2, kf: false, set: ["control.mpc.q=[20,20,20,20]", "control.mpc.r_delta=[0,0,0,0]"]}
  - {name: TC-MPC+KF (held), controller: tcmpc, kf: true, set: ["control.mpc.q=[5,5,5,5]", "control.mpc.r_delta=[3,3,3,3]"]}
scenarios:
  - name: nominal
    set: [mission.enabled=false, sim.duration=10]
  - name: dropout
    config: sim_gate_dropout.yaml
    set: [mission.enabled=false, sim.duration=10]
  - name: edge
    config: sim_gate_edge.yaml
    set: [mission.enabled=false, sim.duration=10]
