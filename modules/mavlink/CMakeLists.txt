tcmpc_add_module(mavlink
  SOURCES src/mavlink.cpp src/session.cpp src/udp.cpp src/client.cpp
  DEPS tcmpc::common Eigen3::Eigen Threads::Threads)
tcmpc_add_test(mavlink_test SOURCES test/mavlink_test.cpp DEPS tcmpc::mavlink)
tcmpc_add_test(session_test SOURCES test/session_test.cpp DEPS tcmpc::mavlink)
