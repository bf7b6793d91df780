if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
  add_executable(tcmpc-ibvs main.cpp)
  target_link_libraries(tcmpc-ibvs PRIVATE tcmpc::runner tcmpc::config CLI11::CLI11)
endif()
