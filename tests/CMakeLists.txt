# End-to-end tests: drive the built CLI as a user would and check its files and exit codes.
tcmpc_add_test(cli_test SOURCES cli_test.cpp DEPS nlohmann_json::nlohmann_json tcmpc::testing)
target_compile_definitions(cli_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(cli_test tcmpc-ibvs)
tcmpc_add_test(closed_loop_test SOURCES closed_loop_test.cpp DEPS tcmpc::runner tcmpc::config)
tcmpc_add_test(interrupt_test SOURCES interrupt_test.cpp DEPS nlohmann_json::nlohmann_json tcmpc::testing)
target_compile_definitions(interrupt_test PRIVATE TCMPC_CLI="$<TARGET_FILE:tcmpc-ibvs>")
add_dependencies(interrupt_test tcmpc-ibvs)
tcmpc_add_test(render_loop_test SOURCES render_loop_test.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::detection tcmpc::io tcmpc::render tcmpc::sim
       tcmpc::testing)
tcmpc_add_test(visibility_test SOURCES visibility_test.cpp DEPS tcmpc::runner tcmpc::config)
tcmpc_add_test(replay_photo_test SOURCES replay_photo_test.cpp
  DEPS tcmpc::runner tcmpc::config tcmpc::detection tcmpc::io opencv_core opencv_imgcodecs
       opencv_imgproc)
target_compile_definitions(replay_photo_test PRIVATE TCMPC_PYTHON3="${Python3_EXECUTABLE}")
