// A floating-point RGB image in memory: the type the math core takes for environment maps.
// Pure data; reading and writing files is host/io/image_io.h.
#pragma once
#include <cstddef>
#include <vector>

namespace prt {

// Row-major, row 0 is the top row; three floats (linear R, G, B) per pixel.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<float> rgb;  // size 3 * width * height

  float* pixel(int x, int y) { return &rgb[3 * (static_cast<std::size_t>(y) * width + x)]; }
  const float* pixel(int x, int y) const {
    return &rgb[3 * (static_cast<std::size_t>(y) * width + x)];
  }
};

}  // namespace prt
