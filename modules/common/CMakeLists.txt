tcmpc_add_module(common DEPS Eigen3::Eigen)
tcmpc_add_test(common_test SOURCES test/params_test.cpp test/geometry_test.cpp DEPS tcmpc::common)

# Test-only helpers (tcmpc/testing/*.h): seeded random data, a counting operator new,
# the regex of Eigen's runtime no-malloc assertion.
add_library(tcmpc_testing INTERFACE)
target_include_directories(tcmpc_testing INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/testing)
target_link_libraries(tcmpc_testing INTERFACE Eigen3::Eigen)
add_library(tcmpc::testing ALIAS tcmpc_testing)
