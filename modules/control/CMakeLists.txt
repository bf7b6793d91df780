tcmpc_add_module(control
  SOURCES src/ibvs.cpp src/limiter.cpp src/factory.cpp src/mpc.cpp src/terminal.cpp
  DEPS tcmpc::common tcmpc::qp Eigen3::Eigen)
tcmpc_add_test(control_test
  SOURCES test/limiter_test.cpp test/ibvs_test.cpp test/mpc_test.cpp test/terminal_test.cpp
  DEPS tcmpc::control)
tcmpc_add_test(control_visp_test
  SOURCES test/ibvs_visp_test.cpp
  DEPS tcmpc::control tcmpc::features visp::core visp::visual_features visp::vs visp::robot)
