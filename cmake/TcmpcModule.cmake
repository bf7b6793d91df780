# tcmpc_add_module(<name> SOURCES ... [DEPS ...] [PRIVATE_DEPS ...])
# One library per module: target tcmpc_<name>, alias tcmpc::<name>, public headers
# in modules/<name>/include/tcmpc/<name>/.
function(tcmpc_add_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  if(M_SOURCES)
    add_library(tcmpc_${name} STATIC ${M_SOURCES})
    target_include_directories(tcmpc_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(tcmpc_${name} PUBLIC ${M_DEPS} PRIVATE ${M_PRIVATE_DEPS})
  else()
    add_library(tcmpc_${name} INTERFACE)
    target_include_directories(tcmpc_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(tcmpc_${name} INTERFACE ${M_DEPS})
  endif()
  add_library(tcmpc::${name} ALIAS tcmpc_${name})
endfunction()

# tcmpc_add_test(<name> SOURCES ... [DEPS ...] [COST seconds] [PROPERTIES key value ...])
# A GoogleTest executable registered with CTest, one CTest test per TEST(); PROPERTIES are
# set on every one of them (e.g. FIXTURES_REQUIRED, and ENVIRONMENT_MODIFICATION
# "VAR=set:value" for the variable that names the fixture's files: ENVIRONMENT is taken).
function(tcmpc_add_test name)
  if(NOT TCMPC_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(T "" "COST" "SOURCES;DEPS;PROPERTIES" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_DEPS} GTest::gtest GTest::gtest_main)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_compile_definitions(${name} PRIVATE TCMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # COST: ctest -j starts the costliest tests first (before it has timings of its own, as
  # on a fresh build), so that a long test does not start last and hold up the end.
  if(NOT T_COST)
    set(T_COST 0)
  endif()
  # LP_NUM_THREADS=0: Mesa's llvmpipe rasterises in the rendering thread. ctest -j keeps
  # every core busy with a test of its own, so its worker threads bought no time, only
  # hand-offs (the same images either way).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 WORKING_DIRECTORY ${CMAKE_BINARY_DIR}
    PROPERTIES COST ${T_COST} ENVIRONMENT LP_NUM_THREADS=0 ${T_PROPERTIES})
endfunction()

# tcmpc_add_bench(<name> SOURCES ... [DEPS ...]): a Google Benchmark program in build/bin.
function(tcmpc_add_bench name)
  if(NOT TCMPC_BUILD_BENCH)
    return()
  endif()
  cmake_parse_arguments(B "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_DEPS} benchmark::benchmark)
endfunction()
