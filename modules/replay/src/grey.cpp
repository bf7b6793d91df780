#include "grey.h"

#include <cstring>

#include "tcmpc/common/luma.h"

namespace tcmpc::replay {

bool toGrey(const cv::Mat& m, vpImage<unsigned char>* out, std::string* error) {
  const int rows = m.rows, cols = m.cols;
  if (rows <= 0 || cols <= 0) {
    *error = "empty image";
    return false;
  }
  out->resize(static_cast<unsigned>(rows), static_cast<unsigned>(cols));
  switch (m.type()) {
    case CV_8UC1:
      for (int y = 0; y < rows; ++y)
        std::memcpy((*out)[y], m.ptr<unsigned char>(y), static_cast<size_t>(cols));
      return true;
    case CV_8UC3:
    case CV_8UC4: {
      const int c = m.channels();
      for (int y = 0; y < rows; ++y) {
        const unsigned char* p = m.ptr<unsigned char>(y);
        unsigned char* q = (*out)[y];
        for (int x = 0; x < cols; ++x, p += c) q[x] = common::luma601(p[2], p[1], p[0]);
      }
      return true;
    }
    case CV_16UC1:
      for (int y = 0; y < rows; ++y) {
        const unsigned short* p = m.ptr<unsigned short>(y);
        unsigned char* q = (*out)[y];
        for (int x = 0; x < cols; ++x) q[x] = static_cast<unsigned char>(p[x] >> 8);
      }
      return true;
    default:
      *error = "unsupported pixel type (OpenCV type " + std::to_string(m.type()) + ")";
      return false;
  }
}

}  // namespace tcmpc::replay
