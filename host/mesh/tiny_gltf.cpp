// The one translation unit that compiles tinygltf's implementation (host/mesh/tiny_gltf.h), kept
// apart so that editing a glTF reader or writer does not recompile the library.
#define TINYGLTF_IMPLEMENTATION
#include "host/mesh/tiny_gltf.h"
