tcmpc_add_module(render
  SOURCES src/renderer.cpp
  DEPS tcmpc::features Eigen3::Eigen visp::core
  PRIVATE_DEPS mrpt::opengl)
tcmpc_add_test(render_test
  SOURCES test/render_test.cpp
  DEPS tcmpc::render tcmpc::features visp::core)
