tcmpc_add_module(replay
  SOURCES src/source.cpp src/grey.cpp src/bag_source.cpp
  DEPS tcmpc::common tcmpc::features visp::core
  PRIVATE_DEPS tcmpc::io opencv_core opencv_imgcodecs opencv_videoio)
tcmpc_add_test(replay_test
  SOURCES test/source_test.cpp
  DEPS tcmpc::replay tcmpc::testing visp::core opencv_core opencv_imgcodecs opencv_videoio)
