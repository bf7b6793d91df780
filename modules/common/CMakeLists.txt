tcmpc_add_module(common DEPS Eigen3::Eigen)
tcmpc_add_test(common_test SOURCES test/params_test.cpp test/geometry_test.cpp DEPS tcmpc::common)
