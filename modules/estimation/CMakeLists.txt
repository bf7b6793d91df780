tcmpc_add_module(estimation
  SOURCES src/kalman_filter.cpp
  DEPS tcmpc::common Eigen3::Eigen)
tcmpc_add_test(estimation_test
  SOURCES test/kalman_filter_test.cpp
  DEPS tcmpc::estimation)
