tcmpc_add_module(sitl
  SOURCES src/sitl.cpp src/sim_device.cpp src/px4_receiver.cpp
  DEPS tcmpc::mavlink tcmpc::replay tcmpc::sim Threads::Threads)
tcmpc_add_test(sitl_test SOURCES test/sitl_test.cpp DEPS tcmpc::sitl tcmpc::mavlink)
