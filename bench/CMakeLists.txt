# Speed lives here, not in tests (CONVENTIONS.md). Binaries land in build/bin.
#
# qp_bench: a plain timing program (not Google Benchmark) so that it can print its
# one-line-per-horizon result exactly; it links benchmark::benchmark only through the
# shared helper. control_bench: Google Benchmark.
tcmpc_add_bench(qp_bench SOURCES qp_bench.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::control tcmpc::qp tcmpc::sim visp::core)
tcmpc_add_bench(control_bench SOURCES control_bench.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::control tcmpc::features tcmpc::sim)
tcmpc_add_bench(image_bench SOURCES image_bench.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::detection tcmpc::features tcmpc::render tcmpc::sim)
# qp_replay: the QPs qp_bench --record wrote, re-solved and checked; QP and control only, so
# that it runs under valgrind (libraries the flight links use instructions valgrind lacks).
tcmpc_add_bench(qp_replay SOURCES qp_replay.cpp DEPS tcmpc::control tcmpc::qp)
