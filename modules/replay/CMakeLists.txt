tcmpc_add_module(replay
  SOURCES src/source.cpp src/grey.cpp src/image_msg.cpp src/bag_source.cpp
    src/ros2_source.cpp src/mcap_storage.cpp src/db3_storage.cpp src/euroc_source.cpp
    src/v4l2_convert.cpp src/v4l2_grey.cpp
    src/v4l2_source.cpp
  DEPS tcmpc::common tcmpc::features visp::core
  PRIVATE_DEPS tcmpc::io opencv_core opencv_imgcodecs opencv_videoio yaml-cpp)
# ROS 2 bags: MCAP chunks through Debian's libzstd and liblz4, .db3 through libsqlite3.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
find_package(SQLite3 REQUIRED)
target_link_libraries(tcmpc_replay PRIVATE PkgConfig::ZSTD PkgConfig::LZ4 SQLite::SQLite3)
# ROS bags (src/bag_source.cpp only): the catkin configs give include dirs and libraries,
# no targets. SYSTEM: their headers are not ours to warn about.
target_include_directories(tcmpc_replay SYSTEM PRIVATE ${rosbag_storage_INCLUDE_DIRS}
  ${roscpp_serialization_INCLUDE_DIRS} ${sensor_msgs_INCLUDE_DIRS})
target_link_libraries(tcmpc_replay PRIVATE ${rosbag_storage_LIBRARIES}
  ${roscpp_serialization_LIBRARIES} ${sensor_msgs_LIBRARIES})
tcmpc_add_test(replay_test
  SOURCES test/source_test.cpp
  DEPS tcmpc::replay tcmpc::io tcmpc::testing visp::core opencv_core opencv_imgcodecs opencv_videoio)
# The bag test writes its bags with Debian's python3-rosbag (test/write_bags.py), a writer
# independent of rosbag_storage, and its PNGs with ViSP (visp::io, whose headers include
# OpenCV's: opencv_core gives their folder).
# Under ctest the bags are written once, by the fixture test replay_bags_written, for every
# test of the program (each runs in its own process); run by hand, the program writes them.
set(TCMPC_ROS1_BAGS ${CMAKE_BINARY_DIR}/test_data/ros1_bags)
tcmpc_add_test(replay_bag_test
  SOURCES test/bag_test.cpp
  DEPS tcmpc::replay tcmpc::testing visp::core visp::io opencv_core
  PROPERTIES FIXTURES_REQUIRED ros1_bags
             ENVIRONMENT_MODIFICATION TCMPC_ROS1_BAGS=set:${TCMPC_ROS1_BAGS})
if(TARGET replay_bag_test)
  add_test(NAME replay_bags_written
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/write_bags.py ${TCMPC_ROS1_BAGS})
  set_tests_properties(replay_bags_written PROPERTIES FIXTURES_SETUP ros1_bags)
  target_include_directories(replay_bag_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_definitions(replay_bag_test PRIVATE TCMPC_PYTHON3="${Python3_EXECUTABLE}")
endif()
# V4L2: no camera needed; the conversions, choices and messages are tested through the
# internal headers (src/v4l2_convert.h, src/v4l2_device.h).
tcmpc_add_test(v4l2_test
  SOURCES test/v4l2_test.cpp
  DEPS tcmpc::replay tcmpc::testing visp::core opencv_core opencv_imgcodecs)
if(TARGET v4l2_test)
  target_include_directories(v4l2_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
endif()
# The V4L2 rules that need no buffer or node on their own: only v4l2_convert.cpp's object is
# pulled in, not the MJPEG decoder's (v4l2_grey.cpp), so no OpenCV codecs or GDAL to load.
tcmpc_add_test(v4l2_rules_test SOURCES test/v4l2_rules_test.cpp DEPS tcmpc::replay visp::core)
if(TARGET v4l2_rules_test)
  target_include_directories(v4l2_rules_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
endif()
