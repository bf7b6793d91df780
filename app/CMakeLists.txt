# The CLI: its commands in a library (so that tests can call the failure mapping and read
# the exit-code table) and main. The commands reach the runner's flights only through the
# engine (engine.h), a library the program loads once a command has parsed: the program
# itself then links none of the detection, rendering and replay libraries.
add_library(tcmpc_cli STATIC cli.cpp failure.cpp run_flags.cpp printers.cpp engine.cpp
  commands/simulate.cpp commands/replay.cpp commands/live.cpp commands/compare.cpp)
target_include_directories(tcmpc_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tcmpc_cli PUBLIC tcmpc::runner tcmpc::config tcmpc::compare tcmpc::common
  CLI11::CLI11 ${CMAKE_DL_LIBS})
# compare draws its plots with scripts/plot.py of this source tree.
target_compile_definitions(tcmpc_cli PRIVATE TCMPC_SCRIPTS_DIR="${CMAKE_SOURCE_DIR}/scripts")

# The engine: the runner and everything it links, beside the program (build/bin), which
# looks for it there. -z defs: a symbol missing from the link fails the build, not the load.
add_library(tcmpc-ibvs-engine MODULE engine_library.cpp)
target_include_directories(tcmpc-ibvs-engine PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tcmpc-ibvs-engine PRIVATE tcmpc::runner)
target_link_options(tcmpc-ibvs-engine PRIVATE -Wl,-z,defs)
set_target_properties(tcmpc-ibvs-engine PROPERTIES LIBRARY_OUTPUT_DIRECTORY
  ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})

add_executable(tcmpc-ibvs main.cpp)
target_link_libraries(tcmpc-ibvs PRIVATE tcmpc_cli)
# Everything that runs the program runs its engine as well.
add_dependencies(tcmpc-ibvs tcmpc-ibvs-engine)
