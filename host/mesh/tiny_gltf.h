// tinygltf (libtinygltf-dev 2.7, /usr/include/tiny_gltf.h) with the project's one set of options.
// Include this, never <tiny_gltf.h>: every translation unit must see the same options (they
// change the library's types), and the header's own warnings are silenced here, for it alone
// (`#pragma GCC system_header`; GCC and Clang honour it). The implementation is compiled once,
// in host/mesh/tiny_gltf.cpp (TINYGLTF_IMPLEMENTATION); we do not link Debian's libtinygltf.so.
// Options: images are neither decoded nor written (prt reads geometry only: no stb dependency
// in this layer) and external image files are not opened. JSON is nlohmann-json's.
#pragma once
#pragma GCC system_header

#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
