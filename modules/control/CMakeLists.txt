tcmpc_add_module(control
  SOURCES src/ibvs.cpp src/limiter.cpp src/factory.cpp src/mpc.cpp
          src/mpc_velocity_lag.cpp src/mpc_corners.cpp src/terminal.cpp
  DEPS tcmpc::common tcmpc::qp Eigen3::Eigen)
tcmpc_add_test(control_test
  SOURCES test/limiter_test.cpp test/ibvs_test.cpp test/mpc_test.cpp test/terminal_test.cpp
          test/mpc_velocity_lag_test.cpp
  DEPS tcmpc::control)
tcmpc_add_test(control_visp_test
  SOURCES test/ibvs_visp_test.cpp
  DEPS tcmpc::control tcmpc::features visp::core visp::visual_features visp::vs visp::robot)

# No heap in MpcController::update(): every translation unit that runs Eigen code in it is
# compiled into this target with EIGEN_RUNTIME_NO_MALLOC (and assertions on, which Release
# would compile out), as in qp_noalloc_test.
tcmpc_add_test(mpc_noalloc_test
  SOURCES test/mpc_noalloc_test.cpp src/mpc.cpp src/mpc_velocity_lag.cpp src/mpc_corners.cpp
          src/terminal.cpp
          ${PROJECT_SOURCE_DIR}/modules/qp/src/qp.cpp
  DEPS Eigen3::Eigen tcmpc::common tcmpc::testing)
if(TARGET mpc_noalloc_test)
  target_include_directories(mpc_noalloc_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include
                             ${PROJECT_SOURCE_DIR}/modules/qp/include)
  target_compile_definitions(mpc_noalloc_test PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  target_compile_options(mpc_noalloc_test PRIVATE -UNDEBUG)
endif()
