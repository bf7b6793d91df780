tcmpc_add_module(sim
  SOURCES src/quadrotor.cpp src/simulator.cpp
  DEPS tcmpc::features tcmpc::render tcmpc::common Eigen3::Eigen visp::core)
tcmpc_add_test(sim_test
  SOURCES test/quadrotor_test.cpp test/simulator_test.cpp test/loss_test.cpp test/camera_test.cpp
  DEPS tcmpc::sim)
