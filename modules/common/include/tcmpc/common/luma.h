// Grey from colour, one formula for the renderer and the detector's colour input.
#pragma once

#include <cstdint>

namespace tcmpc::common {

/// ITU-R BT.601 luma in integers: (77 R + 150 G + 29 B) / 256, 0-255.
constexpr std::uint8_t luma601(unsigned r, unsigned g, unsigned b) {
  return static_cast<std::uint8_t>((77u * r + 150u * g + 29u * b) >> 8);
}

}  // namespace tcmpc::common
