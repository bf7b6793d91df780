// OpenCV image -> the project's grey (internal to the replay module).
#pragma once

#include <visp3/core/vpImage.h>

#include <opencv2/core.hpp>
#include <string>

namespace tcmpc::replay {

/// Grey copy of `m`: 8-bit 1, 3 (BGR) or 4 (BGRA) channels, or 16-bit 1 channel (>> 8).
/// Colour goes through common::luma601, the same formula as every other colour input.
/// @return false with *error set for any other type.
bool toGrey(const cv::Mat& m, vpImage<unsigned char>* out, std::string* error);

}  // namespace tcmpc::replay
