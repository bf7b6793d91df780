if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
  add_executable(tcmpc-ibvs main.cpp)
  target_link_libraries(tcmpc-ibvs PRIVATE tcmpc::runner tcmpc::config tcmpc::compare
    CLI11::CLI11)
  # compare draws its plots with scripts/plot.py of this source tree.
  target_compile_definitions(tcmpc-ibvs PRIVATE TCMPC_SCRIPTS_DIR="${CMAKE_SOURCE_DIR}/scripts")
endif()
