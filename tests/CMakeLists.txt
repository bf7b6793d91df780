# End-to-end tests: drive the built CLI as a user would and check its files and exit codes.
tcmpc_add_test(cli_test SOURCES cli_test.cpp
  DEPS nlohmann_json::nlohmann_json tcmpc::testing tcmpc::common tcmpc::compare)
target_compile_definitions(cli_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(cli_test tcmpc-ibvs)
# Hostile inputs end to end (geometric camera, seconds): a recursive YAML alias, a huge
# pattern width, limiter ceilings, replay's time flags, wild camera XML, an IPv6 autopilot
# address and an image header claiming 60000x60000 px; exit 2 naming the culprit, or the
# frame skipped, and no input file changed.
tcmpc_add_test(hostile_inputs_test SOURCES hostile_inputs_test.cpp
  DEPS nlohmann_json::nlohmann_json tcmpc::testing tcmpc::compare)
target_compile_definitions(hostile_inputs_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(hostile_inputs_test tcmpc-ibvs)
# COST (s, roughly, on 2 cores): the long ones start first under ctest -j.
tcmpc_add_test(closed_loop_test SOURCES closed_loop_test.cpp DEPS tcmpc::runner tcmpc::config
  COST 100)
# A course of three gates crossed in order, tag and gate targets (geometric, seconds).
tcmpc_add_test(course_test SOURCES course_test.cpp DEPS tcmpc::runner tcmpc::config COST 10)
# The filter's innovations unit and white on geometric flights (seconds).
tcmpc_add_test(innovation_test SOURCES innovation_test.cpp DEPS tcmpc::runner tcmpc::config
  COST 15)
# The run folder end to end: inputs are never outputs, one writer, one run's files, and a
# summary for a run that fails early.
tcmpc_add_test(run_folder_cli_test SOURCES run_folder_cli_test.cpp
  DEPS nlohmann_json::nlohmann_json tcmpc::testing)
target_compile_definitions(run_folder_cli_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>"
  TCMPC_PYTHON3="${Python3_EXECUTABLE}")
add_dependencies(run_folder_cli_test tcmpc-ibvs)
tcmpc_add_test(interrupt_test SOURCES interrupt_test.cpp DEPS nlohmann_json::nlohmann_json tcmpc::testing)
target_compile_definitions(interrupt_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(interrupt_test tcmpc-ibvs)
tcmpc_add_test(render_loop_test SOURCES render_loop_test.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::detection tcmpc::io tcmpc::render tcmpc::sim
       tcmpc::testing
  COST 40)
tcmpc_add_test(gate_detection_test SOURCES gate_detection_test.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::detection tcmpc::render tcmpc::sim opencv_core
       opencv_imgcodecs
  COST 120)
tcmpc_add_test(visibility_test SOURCES visibility_test.cpp DEPS tcmpc::runner tcmpc::config)
tcmpc_add_test(replay_photo_test SOURCES replay_photo_test.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::detection tcmpc::io opencv_core opencv_imgcodecs
       opencv_imgproc)
target_compile_definitions(replay_photo_test PRIVATE TCMPC_PYTHON3="${Python3_EXECUTABLE}")

# The PX4 link end to end with an independent MAVLink decoder: the npm package node-mavlink
# plays PX4 on UDP loopback while the CLI replays a dataset in real time, and its decoded
# setpoints are checked against steps.csv (tests/peers/node-mavlink/README.md); the self-test
# proves that the checks fail on planted faults. scripts/setup.sh --tests installs node and
# the locked npm packages (scripts/test.sh passes it). Without node both tests still run,
# and fail saying so.
find_program(NODE node)
set(NODE_MAVLINK_PEER ${CMAKE_SOURCE_DIR}/tests/peers/node-mavlink)
if(NODE)
  add_test(NAME node_mavlink_peer
    COMMAND bash ${NODE_MAVLINK_PEER}/run_test.sh $<TARGET_FILE:tcmpc-ibvs>
            ${CMAKE_SOURCE_DIR}/datasets/sim_gate_approach)
  add_test(NAME node_mavlink_checker_selftest COMMAND bash ${NODE_MAVLINK_PEER}/check_selftest.sh)
  set_tests_properties(node_mavlink_peer node_mavlink_checker_selftest PROPERTIES
    ENVIRONMENT "NODE=${NODE};PYTHON=${Python3_EXECUTABLE}" TIMEOUT 300 COST 50)
else()
  foreach(t node_mavlink_peer node_mavlink_checker_selftest)
    add_test(NAME ${t} COMMAND bash -c
      "echo '${t}: node was not found when CMake configured: run scripts/setup.sh --tests (it installs node and the npm packages of tests/peers/node-mavlink), then configure again' >&2; exit 1")
  endforeach()
endif()
# `live` against the simulated PX4 at real time (sim://): the closed loop and every failsafe.
tcmpc_add_test(live_test SOURCES live_test.cpp DEPS nlohmann_json::nlohmann_json tcmpc::testing
  tcmpc::compare)
target_compile_definitions(live_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(live_test tcmpc-ibvs)
# `live --device` on a V4L2 node that tests/fake_v4l2 (preloaded) plays at the libc
# boundary: mmap streaming, sequence gaps, driver timestamps, EAGAIN, EIO, a stall.
add_library(fake_v4l2 MODULE fake_v4l2/fake_v4l2.cpp)
target_link_libraries(fake_v4l2 PRIVATE ${CMAKE_DL_LIBS})
# Default visibility: its libc functions must interpose on the program's (the build's
# preset is hidden).
set_target_properties(fake_v4l2 PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests
  CXX_VISIBILITY_PRESET default)
tcmpc_add_test(v4l2_live_test SOURCES v4l2_live_test.cpp
  DEPS nlohmann_json::nlohmann_json tcmpc::testing)
if(TARGET v4l2_live_test)
  target_compile_definitions(v4l2_live_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>"
    TCMPC_FAKE_V4L2="$<TARGET_FILE:fake_v4l2>")
  add_dependencies(v4l2_live_test tcmpc-ibvs fake_v4l2)
endif()
# `compare` and `compare-merge` end to end (geometric, seconds): --jobs and --shard give the
# same bytes, failures are counted, and the regression gate against tests/data's baseline.
tcmpc_add_test(compare_cli_test SOURCES compare_cli_test.cpp DEPS tcmpc::testing COST 25)
target_compile_definitions(compare_cli_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(compare_cli_test tcmpc-ibvs)
# compare's worker processes: a worker's run folders are the bytes of separate processes
# (rendered), a killed worker loses only its run, SIGINT to compare ends the runs (~15 s).
tcmpc_add_test(compare_worker_test SOURCES compare_worker_test.cpp
  DEPS tcmpc::testing nlohmann_json::nlohmann_json)
target_compile_definitions(compare_worker_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(compare_worker_test tcmpc-ibvs)
# compare keeps to --out and to one sweep: names and seeds that would leave or share a run
# folder, foreign or missing shards in compare-merge, a rerun into the same --out (seconds).
tcmpc_add_test(compare_safety_test SOURCES compare_safety_test.cpp DEPS tcmpc::testing tcmpc::compare)
target_compile_definitions(compare_safety_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(compare_safety_test tcmpc-ibvs)
# scripts/plot.py (Debian's python3-matplotlib, which scripts/setup.sh installs) on two short
# geometric runs and a hand-written compare folder: every PNG written and a real picture, the
# same bytes twice, missing inputs refused.
add_test(NAME plot_script
  COMMAND bash ${CMAKE_SOURCE_DIR}/tests/plot_test.sh $<TARGET_FILE:tcmpc-ibvs> ${CMAKE_SOURCE_DIR})
set_tests_properties(plot_script PROPERTIES ENVIRONMENT "PYTHON=${Python3_EXECUTABLE}" TIMEOUT 120
  COST 50)
# scripts/tune.py's rule (most settled starts, then settling time + 5 s x RMSE_joint
# generated, then the point nearest the default gains), its reading of compare's runs.csv and
# summary.json, its grid and the tuned config it writes, on small fixed tables (no runs).
add_test(NAME tune_script
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/tune_test.py ${CMAKE_SOURCE_DIR})
# The exit-code table: every exception the commands throw maps to its kind and code, and
# docs/cli.md's and README.md's tables are the code's.
tcmpc_add_test(exit_codes_test SOURCES exit_codes_test.cpp DEPS tcmpc_cli)
# Every command of README.md's sh blocks, run as written in a fresh copy of the checkout
# (HEAD's tree plus the README under test) against this build, each exiting 0; the two
# set-up commands, marked `# setup`, are skipped. Real-time live runs and a small compare
# sweep: about a minute on an idle machine (194 s measured inside the full suite, load 19).
add_test(NAME readme_commands
  COMMAND bash ${CMAKE_SOURCE_DIR}/tests/readme_commands_test.sh ${CMAKE_BINARY_DIR}
          ${CMAKE_SOURCE_DIR})
set_tests_properties(readme_commands PROPERTIES TIMEOUT 600 COST 35)
# The softened MPC problem answers as the hard one wherever that is feasible (whole flights).
tcmpc_add_test(soft_fallback_test SOURCES soft_fallback_test.cpp DEPS tcmpc::runner tcmpc::config)
# Recovery from starts with the tag outside the visibility window: smooth and in view.
tcmpc_add_test(recovery_test SOURCES recovery_test.cpp DEPS tcmpc::runner tcmpc::config)

# Other programs' datasets (MRPT rawlogs written through MRPT's API, ROS 2 bags, EuRoC)
# replay like the folder of the same PNGs.
# The ROS 2 bags are written by tests/peers/ros2-bag-writer (node, npm packages installed by
# scripts/setup.sh --tests; python3 for the sqlite3 ones).
# What the tests read is made once per ctest run, into one folder, by two fixture tests:
# datasets_folder_replayed replays the folder they are compared with, ros2_bags_written
# writes every ROS 2 bag (one node and one python process for all). Run by hand, the
# program makes its own. (One fixture and one variable: gtest_discover_tests passes no
# list-valued property, and tcmpc_add_test already sets ENVIRONMENT.)
find_program(DATASETS_NODE node)
set(TCMPC_DATASETS_FIXTURES ${CMAKE_BINARY_DIR}/test_data/datasets)
tcmpc_add_test(datasets_test SOURCES datasets_test.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::replay tcmpc::io mrpt::obs opencv_core opencv_calib3d
  PROPERTIES FIXTURES_REQUIRED datasets_fixtures
             ENVIRONMENT_MODIFICATION TCMPC_DATASETS_FIXTURES=set:${TCMPC_DATASETS_FIXTURES})
if(TARGET datasets_test)
  file(MAKE_DIRECTORY ${TCMPC_DATASETS_FIXTURES})
  add_test(NAME datasets_folder_replayed
    COMMAND datasets_test --write-folder-reference ${TCMPC_DATASETS_FIXTURES}/folder_reference.txt)
  add_test(NAME ros2_bags_written
    COMMAND datasets_test --write-ros2-bags ${TCMPC_DATASETS_FIXTURES}/ros2_bags)
  set_tests_properties(datasets_folder_replayed ros2_bags_written PROPERTIES
    FIXTURES_SETUP datasets_fixtures)
endif()
target_compile_definitions(datasets_test PRIVATE TCMPC_PYTHON3="${Python3_EXECUTABLE}"
  TCMPC_NODE="$<IF:$<BOOL:${DATASETS_NODE}>,${DATASETS_NODE},node>")
