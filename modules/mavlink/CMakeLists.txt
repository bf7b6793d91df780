tcmpc_add_module(mavlink SOURCES src/mavlink.cpp)
tcmpc_add_test(mavlink_test SOURCES test/mavlink_test.cpp DEPS tcmpc::mavlink)
