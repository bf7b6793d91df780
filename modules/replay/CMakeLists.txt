tcmpc_add_module(replay
  SOURCES src/source.cpp src/bag_source.cpp
  DEPS tcmpc::common tcmpc::features visp::core
  PRIVATE_DEPS tcmpc::io ${OpenCV_LIBS})
tcmpc_add_test(replay_test
  SOURCES test/source_test.cpp
  DEPS tcmpc::replay tcmpc::testing visp::core)
