# The controllers' and the simulator's enum tables check the names in a compare config
# (header-only use of their name tables).
tcmpc_add_module(compare
  SOURCES src/config.cpp src/sweep.cpp src/summary.cpp src/metric_table.cpp src/table.cpp
          src/gate.cpp src/merge.cpp src/record.cpp src/text.cpp src/worker.cpp
  DEPS tcmpc::runner
  PRIVATE_DEPS tcmpc::control tcmpc::sim yaml-cpp nlohmann_json::nlohmann_json)
tcmpc_add_test(compare_test SOURCES test/compare_test.cpp test/metric_table_test.cpp
  test/worker_test.cpp
  DEPS tcmpc::compare tcmpc::testing nlohmann_json::nlohmann_json)
