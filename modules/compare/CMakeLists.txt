tcmpc_add_module(compare
  SOURCES src/compare.cpp
  PRIVATE_DEPS yaml-cpp nlohmann_json::nlohmann_json)
