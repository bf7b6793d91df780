tcmpc_add_module(runner
  SOURCES src/runner.cpp src/run_folder.cpp src/records.cpp src/qp_dump.cpp src/stats.cpp
          src/summary.cpp src/stop.cpp src/simulate.cpp src/replay.cpp
          src/image_frontend.cpp src/autopilot_link.cpp src/live.cpp src/frame_reader.cpp
          src/frame_loop.cpp src/resources.cpp
  DEPS tcmpc::pipeline tcmpc::config tcmpc::metrics tcmpc::sim tcmpc::detection tcmpc::io
    tcmpc::replay tcmpc::mavlink tcmpc::sitl nlohmann_json::nlohmann_json)
tcmpc_add_test(runner_test SOURCES test/runner_test.cpp DEPS tcmpc::runner tcmpc::testing)
# The records' tests (run folder, statistics, steps.csv, summary.json) built from those
# sources alone: no detection, rendering or replay libraries to load, so its 20-odd test
# processes start in milliseconds instead of 0.26 s each.
tcmpc_add_test(records_test
  SOURCES test/records_test.cpp src/records.cpp src/run_folder.cpp src/stats.cpp src/summary.cpp
  DEPS tcmpc::pipeline tcmpc::metrics tcmpc::testing nlohmann_json::nlohmann_json)
if(TARGET records_test)
  # records.h names the detector's types: its headers, not its library.
  target_include_directories(records_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include
    $<TARGET_PROPERTY:tcmpc_detection,INTERFACE_INCLUDE_DIRECTORIES>)
endif()
