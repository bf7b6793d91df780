tcmpc_add_module(runner
  SOURCES src/runner.cpp src/run_folder.cpp src/records.cpp src/qp_dump.cpp src/stats.cpp
          src/summary.cpp src/stop.cpp src/simulate.cpp src/replay.cpp
          src/image_frontend.cpp src/autopilot_link.cpp src/live.cpp src/frame_reader.cpp
          src/frame_loop.cpp src/resources.cpp
  DEPS tcmpc::pipeline tcmpc::config tcmpc::metrics tcmpc::sim tcmpc::detection tcmpc::io
    tcmpc::replay tcmpc::mavlink tcmpc::sitl nlohmann_json::nlohmann_json)
tcmpc_add_test(runner_test SOURCES test/runner_test.cpp DEPS tcmpc::runner tcmpc::testing)
