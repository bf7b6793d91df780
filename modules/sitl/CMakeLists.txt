tcmpc_add_module(sitl
  SOURCES src/sitl.cpp src/sim_device.cpp src/px4_receiver.cpp
  DEPS tcmpc::mavlink tcmpc::replay tcmpc::sim Threads::Threads)
tcmpc_add_test(sitl_test SOURCES test/sitl_test.cpp DEPS tcmpc::sitl tcmpc::mavlink)
# The tests that need no simulated autopilot or camera: they pull in only sim_device.cpp's
# and px4_receiver.cpp's objects, not the simulator's, so no MRPT or OpenCV to load.
tcmpc_add_test(sitl_receiver_test SOURCES test/receiver_device_test.cpp
  DEPS tcmpc::sitl tcmpc::mavlink)
