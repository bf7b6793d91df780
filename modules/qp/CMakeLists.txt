tcmpc_add_module(qp SOURCES src/qp.cpp DEPS Eigen3::Eigen tcmpc::common)

# qp_reference_test.cpp reads the cvxopt-checked set (tests/data/qp_reference) and warm-starts
# the flight's QPs with the controller's row layout (tcmpc::control, for the test only).
tcmpc_add_test(qp_test SOURCES test/qp_test.cpp test/qp_reference_test.cpp
  DEPS tcmpc::qp tcmpc::control tcmpc::testing visp::core nlohmann_json::nlohmann_json)

# The no-allocation proof needs every translation unit that runs Eigen code inside
# solve() compiled with EIGEN_RUNTIME_NO_MALLOC (the check lives in Eigen's inline
# allocator), so this test builds the solver source itself instead of linking tcmpc::qp.
tcmpc_add_test(qp_noalloc_test SOURCES test/qp_noalloc_test.cpp src/qp.cpp
  DEPS Eigen3::Eigen tcmpc::common tcmpc::testing)
if(TARGET qp_noalloc_test)
  target_include_directories(qp_noalloc_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_compile_definitions(qp_noalloc_test PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  # Eigen reports a forbidden allocation through eigen_assert, which NDEBUG (Release)
  # compiles out: keep assertions on in this target. GuardIsActive checks that it fires.
  target_compile_options(qp_noalloc_test PRIVATE -UNDEBUG)
endif()
