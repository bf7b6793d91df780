tcmpc_add_module(config
  SOURCES src/config.cpp
  DEPS tcmpc::control tcmpc::estimation tcmpc::features tcmpc::metrics tcmpc::pipeline
    tcmpc::detection tcmpc::sim tcmpc::mavlink yaml-cpp
  PRIVATE_DEPS visp::core)
tcmpc_add_test(config_test SOURCES test/config_test.cpp DEPS tcmpc::config)
