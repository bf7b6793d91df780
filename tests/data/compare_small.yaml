# The regression gate's sweep in scripts/test.sh (compare_cli_test): geometric camera,
# short runs, so it takes seconds. Its table is tests/data/compare_small_baseline.csv;
# regenerate that (and say why in the commit) when a change is meant to move the numbers:
#   build/bin/tcmpc-ibvs compare --config tests/data/compare_small.yaml --out /tmp/b -q \
#     --no-plots && cp /tmp/b/table.csv tests/data/compare_small_baseline.csv
seeds: [1, 2]
camera_mode: geometric
envelope_seed: 7
variants:
  - {name: IBVS, controller: ibvs, kf: false}
  - {name: MPC2, controller: mpc2, kf: false}
  - {name: TC-MPC+KF, controller: tcmpc, kf: true}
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
