tcmpc_add_module(io
  SOURCES src/rawlog.cpp
  DEPS tcmpc::common tcmpc::features visp::core Eigen3::Eigen
  PRIVATE_DEPS mrpt::obs)
# The test also reads the rawlog with MRPT itself, to check which class carries what.
tcmpc_add_test(rawlog_test
  SOURCES test/rawlog_test.cpp
  DEPS tcmpc::io tcmpc::testing visp::core mrpt::obs)
