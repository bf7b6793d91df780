# A deliberately worse TC-MPC+KF (inputs 30 times dearer: slower), for the gate to catch.
seeds: [1, 2]
camera_mode: geometric
envelope_seed: 7
variants:
  - {name: IBVS, controller: ibvs, kf: false}
  - {name: MPC2, controller: mpc2, kf: false}
  - {name: TC-MPC+KF, controller: tcmpc, kf: true, set: ["control.mpc.r=[30,30,30,30]"]}
scenarios:
  - name: nominal
    set: [mission.enabled=false, sim.duration=6]
  - name: dropout
    config: ../../config/sim_gate_dropout.yaml
    set: [mission.enabled=false, sim.duration=6]
  - name: envelope
    type: envelope
    starts: 3
    set: [mission.enabled=false, sim.duration=6]
    ranges: {distance: [2.0, 3.0], lateral: [-0.6, 0.6], yaw_deg: [-25, 25]}
