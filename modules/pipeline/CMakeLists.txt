tcmpc_add_module(pipeline
  SOURCES src/pipeline.cpp src/records.cpp src/qp_dump.cpp src/simulate.cpp
  DEPS tcmpc::config tcmpc::control tcmpc::estimation tcmpc::features tcmpc::metrics tcmpc::sim
       nlohmann_json::nlohmann_json)
tcmpc_add_test(pipeline_test SOURCES test/pipeline_test.cpp DEPS tcmpc::pipeline)
