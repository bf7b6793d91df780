tcmpc_add_module(control
  SOURCES src/ibvs.cpp src/limiter.cpp src/factory.cpp
  DEPS tcmpc::common Eigen3::Eigen)
tcmpc_add_test(control_test
  SOURCES test/limiter_test.cpp test/ibvs_test.cpp
  DEPS tcmpc::control)
