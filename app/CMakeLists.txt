# The CLI: its commands in a library (so that tests can call the failure mapping and read
# the exit-code table) and main.
add_library(tcmpc_cli STATIC cli.cpp failure.cpp run_flags.cpp printers.cpp commands/simulate.cpp
  commands/replay.cpp commands/live.cpp commands/compare.cpp)
target_include_directories(tcmpc_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tcmpc_cli PUBLIC tcmpc::runner tcmpc::config tcmpc::compare tcmpc::common
  CLI11::CLI11)
# compare draws its plots with scripts/plot.py of this source tree.
target_compile_definitions(tcmpc_cli PRIVATE TCMPC_SCRIPTS_DIR="${CMAKE_SOURCE_DIR}/scripts")

add_executable(tcmpc-ibvs main.cpp)
target_link_libraries(tcmpc-ibvs PRIVATE tcmpc_cli)
