cmake_minimum_required(VERSION 3.18)
project(tcmpc_ibvs VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the QP and the control step are the hot path.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# The flight engine (app/engine.h) is a shared library made of the modules' static
# libraries, so they are position-independent. Hidden visibility: the engine exports its
# one entry point, and within it the compiler calls and inlines as in an executable.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)

option(TCMPC_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TCMPC_BUILD_BENCH "Build the Google Benchmark programs" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(TcmpcModule)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# Only the ViSP components we use are installed (Debian splits them; the CMake
# package config ships only with the all-components metapackage).
find_package(VISPModules REQUIRED COMPONENTS core visual_features vs robot detection io)
# MRPT 2.5: the synthetic camera (opengl, offscreen through EGL) and the rawlog (obs).
find_package(mrpt-opengl REQUIRED)
find_package(mrpt-obs REQUIRED)
# libapriltag: the tag families' bit patterns (the detector itself is ViSP's).
find_package(PkgConfig REQUIRED)
pkg_check_modules(APRILTAG REQUIRED IMPORTED_TARGET apriltag)
# OpenCV (ViSP's dependency, so always there): image files and videos for replay.
# calib3d: the distortion tests check against undistortPoints and projectPoints.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgcodecs imgproc videoio calib3d)
# ROS 1 bags for replay, from Debian (no catkin workspace): rosbag_storage (Bag, View),
# roscpp_serialization (message deserialisation, ros::Time), sensor_msgs (message headers).
# rosbag_storage's config reaches ament_cmake_core, which runs find_package(Python3) and
# imports Debian's ament_package: it must find Debian's python3, not one earlier on PATH
# (pyenv, a venv). The bag tests run their bag writer with the same interpreter.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Debian's python3 (ROS CMake configs)")
endif()
find_package(rosbag_storage REQUIRED)
find_package(roscpp_serialization REQUIRED)
find_package(sensor_msgs REQUIRED)

if(TCMPC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(TCMPC_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

add_compile_options(-Wall -Wextra -Wpedantic)

# Order follows the dependency direction: core maths first, edges last.
foreach(m common mavlink features detection qp control estimation metrics render sim io replay sitl pipeline
    config runner compare)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/modules/${m}/CMakeLists.txt)
    add_subdirectory(modules/${m})
  endif()
endforeach()
add_subdirectory(app)
if(TCMPC_BUILD_TESTS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/CMakeLists.txt)
  add_subdirectory(tests)
endif()
if(TCMPC_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
