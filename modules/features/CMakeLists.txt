tcmpc_add_module(features
  SOURCES src/features.cpp
  DEPS tcmpc::common Eigen3::Eigen
  PRIVATE_DEPS visp::core visp::visual_features)
tcmpc_add_test(features_test
  SOURCES test/features_test.cpp
  DEPS tcmpc::features tcmpc::testing visp::core visp::visual_features opencv_imgproc)
