// Small equirect maps for tests (host/core/image.h, host/core/sh_projection.h convention): a uniform sky
// with a square "sun" of bright texels, the simplest map with energy in every SH band.
// Header-only; image_of builds any image from a function of the texel.
#pragma once

#include <Eigen/Core>
#include <cstddef>

#include "host/core/image.h"

namespace prt::test {

// A W x H image whose texel (x, y), channel c (row 0 at the top) is f(x, y, c).
template <class F>
Image image_of(int W, int H, F f) {
  Image image;
  image.width = W;
  image.height = H;
  image.rgb.resize(3 * static_cast<std::size_t>(W) * static_cast<std::size_t>(H));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int c = 0; c < 3; ++c) image.pixel(x, y)[c] = f(x, y, c);
  return image;
}

// A W x H map of `sky` everywhere but the size x size texels from column x, row y (clipped to
// the map), which are `sun`.
inline Image sun_map(int W, int H, int x, int y, const Eigen::Vector3d& sky,
                     const Eigen::Vector3d& sun, int size = 1) {
  Image m;
  m.width = W;
  m.height = H;
  m.rgb.resize(3 * static_cast<std::size_t>(W) * static_cast<std::size_t>(H));
  for (int j = 0; j < H; ++j)
    for (int i = 0; i < W; ++i) {
      const bool lit = i >= x && i < x + size && j >= y && j < y + size;
      for (int c = 0; c < 3; ++c) m.pixel(i, j)[c] = static_cast<float>(lit ? sun[c] : sky[c]);
    }
  return m;
}

// The same with grey sky and sun.
inline Image sun_map(int W, int H, int x, int y, float sky, float sun, int size = 1) {
  return sun_map(W, H, x, y, Eigen::Vector3d::Constant(sky), Eigen::Vector3d::Constant(sun), size);
}

}  // namespace prt::test
