// What the detection module's test programs share: the camera they image with and the
// message a rejected setting throws.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>

#include "tcmpc/features/features.h"

namespace tcmpc::detection::testing {

/// A 615 px pinhole camera centred on the image (320, 240 for 640 x 480).
inline features::CameraIntrinsics camera(int width = 640, int height = 480) {
  features::CameraIntrinsics k;
  k.px = k.py = 615.0;
  k.u0 = 0.5 * (width - 1) + 0.5;
  k.v0 = 0.5 * (height - 1) + 0.5;
  k.width = width;
  k.height = height;
  return k;
}

/// What `f` throws as std::invalid_argument, or "<nothing thrown>".
inline std::string thrownMessage(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<nothing thrown>";
}

}  // namespace tcmpc::detection::testing
