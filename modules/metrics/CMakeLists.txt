tcmpc_add_module(metrics
  SOURCES src/metrics.cpp
  DEPS tcmpc::common Eigen3::Eigen)
tcmpc_add_test(metrics_test
  SOURCES test/metrics_test.cpp
  DEPS tcmpc::metrics)
