tcmpc_add_module(detection
  SOURCES src/detector.cpp src/roi.cpp src/gate_detector.cpp src/tag_bitmap.cpp
  DEPS tcmpc::common tcmpc::features visp::core Eigen3::Eigen
  PRIVATE_DEPS visp::detection PkgConfig::APRILTAG opencv_core opencv_imgproc)
tcmpc_add_test(detection_test
  SOURCES test/detection_test.cpp
  DEPS tcmpc::detection visp::core)
