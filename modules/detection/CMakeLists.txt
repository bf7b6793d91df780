tcmpc_add_module(detection
  SOURCES src/detector.cpp src/roi.cpp src/gate_detector.cpp src/tag_bitmap.cpp
  DEPS tcmpc::common tcmpc::features visp::core Eigen3::Eigen
  PRIVATE_DEPS visp::detection PkgConfig::APRILTAG opencv_core opencv_imgproc)
tcmpc_add_test(detection_test
  SOURCES test/detection_test.cpp
  DEPS tcmpc::detection visp::core)
# The tag bitmaps and source names on their own: only tag_bitmap.cpp's object is pulled in
# (libapriltag), not the detectors', so no ViSP detection or OpenCV to load.
tcmpc_add_test(detection_bitmap_test
  SOURCES test/bitmap_names_test.cpp
  DEPS tcmpc::detection visp::core)
# The gate detector on its own: gate_detector.cpp, roi.cpp and tag_bitmap.cpp's objects are
# pulled in, not the tag detector's, so OpenCV's core and imgproc load but no ViSP detection.
tcmpc_add_test(drawn_gate_test SOURCES test/drawn_gate_test.cpp DEPS tcmpc::detection)
