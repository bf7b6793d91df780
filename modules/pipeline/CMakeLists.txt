tcmpc_add_module(pipeline
  SOURCES src/pipeline.cpp src/mission.cpp
  DEPS tcmpc::control tcmpc::estimation tcmpc::features)
tcmpc_add_test(pipeline_test SOURCES test/pipeline_test.cpp test/mission_test.cpp
  test/runtime_interaction_test.cpp
  DEPS tcmpc::pipeline tcmpc::testing)
