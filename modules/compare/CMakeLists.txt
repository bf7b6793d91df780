tcmpc_add_module(compare
  SOURCES src/compare.cpp
  PRIVATE_DEPS yaml-cpp nlohmann_json::nlohmann_json)
tcmpc_add_test(compare_test SOURCES test/compare_test.cpp
  DEPS tcmpc::compare tcmpc::testing nlohmann_json::nlohmann_json)
