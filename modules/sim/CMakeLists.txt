tcmpc_add_module(sim
  SOURCES src/quadrotor.cpp src/simulator.cpp
  DEPS tcmpc::features tcmpc::render tcmpc::common Eigen3::Eigen visp::core)
tcmpc_add_test(sim_test
  SOURCES test/simulator_test.cpp test/loss_test.cpp test/camera_test.cpp
  DEPS tcmpc::sim)
# The quadrotor model's tests on their own: quadrotor.cpp is all they link (the simulator's
# object, which builds the renderer, is not pulled in), so no MRPT or OpenCV to load.
tcmpc_add_test(quadrotor_test SOURCES test/quadrotor_test.cpp DEPS tcmpc::sim)
