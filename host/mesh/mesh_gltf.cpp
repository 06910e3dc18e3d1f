#include "host/mesh/mesh_gltf.h"

#include "host/core/error.h"
#include "host/mesh/mesh_census.h"
#include "host/mesh/tiny_gltf.h"

#include <Eigen/Geometry>
#include <cstdint>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <string_view>
#include <vector>

namespace prt {
namespace {

namespace fs = std::filesystem;

// A fatal problem of the file: thrown inside this file, turned into an issue at its entry.
struct Refusal {
  std::string code, message;
};

[[noreturn]] void refuse(std::string code, std::string message) {
  throw Refusal{std::move(code), std::move(message)};
}
[[noreturn]] void unsupported(const std::string& message) {
  refuse("unsupported-feature", message);
}
[[noreturn]] void malformed(const std::string& message) { refuse("malformed", message); }

// ---- The .glb container (checked before tinygltf sees it: tinygltf 2.7 trusts a BIN chunk's
// length up to 8 bytes past the file's end) -----------------------------------------------------

constexpr std::uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr std::uint32_t kGlbJson = 0x4E4F534A;   // "JSON"
constexpr std::size_t kGlbHeaderBytes = 12, kChunkHeaderBytes = 8;

std::uint32_t u32_at(const std::string& bytes, std::size_t offset) {
  std::uint32_t v = 0;
  for (int b = 3; b >= 0; --b)
    v = (v << 8) | static_cast<unsigned char>(bytes[offset + static_cast<std::size_t>(b)]);
  return v;
}

void check_glb_container(const std::string& bytes) {
  const std::size_t size = bytes.size();
  if (size < kGlbHeaderBytes) {
    if (size >= 4 && u32_at(bytes, 0) != kGlbMagic)
      malformed("not a binary glTF file (no 'glTF' magic)");
    refuse("truncated", "the binary glTF file ends inside its 12-byte header (" +
                            std::to_string(size) + " bytes)");
  }
  if (u32_at(bytes, 0) != kGlbMagic) malformed("not a binary glTF file (no 'glTF' magic)");
  const std::uint32_t version = u32_at(bytes, 4);
  if (version != 2)
    unsupported("binary glTF version " + std::to_string(version) + " (prt reads glTF 2.0)");
  const std::uint64_t length = u32_at(bytes, 8);
  if (length > size)
    refuse("truncated", "the binary glTF header declares " + std::to_string(length) +
                            " bytes but the file holds " + std::to_string(size));
  if (length < size)
    malformed("the binary glTF header declares " + std::to_string(length) +
              " bytes but the file holds " + std::to_string(size) + " (trailing data)");
  std::size_t offset = kGlbHeaderBytes;
  for (int chunk = 0; offset < size; ++chunk) {
    if (size - offset < kChunkHeaderBytes)
      refuse("truncated", "the binary glTF file ends inside the header of chunk " +
                              std::to_string(chunk) + " (at byte " + std::to_string(offset) + ")");
    const std::uint64_t chunk_length = u32_at(bytes, offset);
    if (chunk == 0 && u32_at(bytes, offset + 4) != kGlbJson)
      malformed("the first chunk of the binary glTF file is not its JSON chunk");
    if (chunk_length > size - offset - kChunkHeaderBytes)
      refuse("truncated", "chunk " + std::to_string(chunk) + " of the binary glTF file declares " +
                              std::to_string(chunk_length) + " bytes but only " +
                              std::to_string(size - offset - kChunkHeaderBytes) + " remain");
    offset += kChunkHeaderBytes + static_cast<std::size_t>(chunk_length);
  }
  if (offset == kGlbHeaderBytes) refuse("truncated", "the binary glTF file has no JSON chunk");
}

// ---- tinygltf ---------------------------------------------------------------------------------

// Images are not decoded (host/mesh/tiny_gltf.h); tinygltf still hands embedded ones to a loader.
bool ignore_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                  const unsigned char*, int, void*) {
  return true;
}

std::string one_line(std::string_view text) {
  std::string out;
  for (char c : text) out += (c == '\n' ? ' ' : c);
  return std::string(trim(out));
}

tinygltf::Model parse(const std::string& path, const std::string& bytes, bool binary) {
  if (bytes.size() > std::numeric_limits<unsigned int>::max())
    unsupported("a glTF file of 4 GiB or more");
  if (binary) check_glb_container(bytes);
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(ignore_image, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const std::string base_dir = fs::path(path).parent_path().string();
  bool ok = false;
  try {
    const auto length = static_cast<unsigned int>(bytes.size());
    ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn,
                                              reinterpret_cast<const unsigned char*>(bytes.data()),
                                              length, base_dir)
                : loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(), length, base_dir);
  } catch (const std::exception& e) {
    err = e.what();
  }
  if (!ok) {
    const std::string said = one_line(err.empty() ? warn : err);
    const std::string text = "tinygltf could not read the file" +
                             (said.empty() ? std::string() : " (it says: " + said + ")");
    if (said.find("File not found") != std::string::npos ||
        said.find("File read error") != std::string::npos)
      refuse("unreadable", text);
    if (said.find("File size mismatch") != std::string::npos) refuse("truncated", text);
    malformed(text);
  }
  return model;
}

void check_extensions(const tinygltf::Model& model) {
  const auto compressed = [](const std::string& name) {
    if (name == "KHR_draco_mesh_compression")
      unsupported(
          "the mesh is compressed with Draco (KHR_draco_mesh_compression), which prt "
          "does not decode; export it without mesh compression");
    if (name == "EXT_meshopt_compression" || name == "KHR_meshopt_compression")
      unsupported("the buffers are compressed with meshoptimizer (" + name +
                  "), which prt does not decode; export them without compression");
  };
  for (const std::string& name : model.extensionsUsed) compressed(name);
  for (const std::string& name : model.extensionsRequired) {
    compressed(name);
    if (name == "KHR_mesh_quantization")
      unsupported(
          "the file requires KHR_mesh_quantization (integer positions); prt reads float "
          "positions only");
    unsupported("the file requires the extension " + name + ", which prt does not support");
  }
  for (const tinygltf::Mesh& mesh : model.meshes)
    for (const tinygltf::Primitive& p : mesh.primitives)
      for (const auto& [name, value] : p.extensions) compressed(name);
  for (const tinygltf::BufferView& v : model.bufferViews)
    for (const auto& [name, value] : v.extensions) compressed(name);
}

// ---- Accessors ----------------------------------------------------------------------------------

struct Elements {
  const unsigned char* first = nullptr;
  std::size_t count = 0, stride = 0;
};

// The bytes of accessor `index` holding elements of elem_bytes each, bounds checked.
Elements elements(const tinygltf::Model& model, int index, std::size_t elem_bytes,
                  const std::string& what) {
  if (index < 0 || static_cast<std::size_t>(index) >= model.accessors.size())
    malformed(what + " refers to accessor " + std::to_string(index) + ", but the file has " +
              std::to_string(model.accessors.size()));
  const tinygltf::Accessor& a = model.accessors[static_cast<std::size_t>(index)];
  const std::string name = what + " (accessor " + std::to_string(index) + ")";
  if (a.sparse.isSparse) unsupported(name + " is a sparse accessor; prt reads dense ones only");
  if (a.count == 0) return {};
  if (a.bufferView < 0)
    unsupported(name + " has no bufferView (all zeros); prt reads accessors with data only");
  if (static_cast<std::size_t>(a.bufferView) >= model.bufferViews.size())
    malformed(name + " refers to bufferView " + std::to_string(a.bufferView) +
              ", but the file has " + std::to_string(model.bufferViews.size()));
  const tinygltf::BufferView& v = model.bufferViews[static_cast<std::size_t>(a.bufferView)];
  if (v.buffer < 0 || static_cast<std::size_t>(v.buffer) >= model.buffers.size())
    malformed("bufferView " + std::to_string(a.bufferView) + " refers to buffer " +
              std::to_string(v.buffer) + ", but the file has " +
              std::to_string(model.buffers.size()));
  const std::vector<unsigned char>& data = model.buffers[static_cast<std::size_t>(v.buffer)].data;
  if (v.byteOffset > data.size() || v.byteLength > data.size() - v.byteOffset)
    malformed("bufferView " + std::to_string(a.bufferView) + " (bytes " +
              std::to_string(v.byteOffset) + " + " + std::to_string(v.byteLength) +
              ") reaches past the end of buffer " + std::to_string(v.buffer) + " (" +
              std::to_string(data.size()) + " bytes)");
  const std::size_t stride = v.byteStride != 0 ? v.byteStride : elem_bytes;
  if (stride < elem_bytes)
    malformed("bufferView " + std::to_string(a.bufferView) + " has byteStride " +
              std::to_string(stride) + ", less than the " + std::to_string(elem_bytes) +
              "-byte elements of " + name);
  // The last element ends at byteOffset + (count - 1) stride + elem_bytes, within the view.
  const bool fits = a.byteOffset <= v.byteLength && elem_bytes <= v.byteLength - a.byteOffset &&
                    (a.count - 1) <= (v.byteLength - a.byteOffset - elem_bytes) / stride;
  if (!fits)
    malformed(name + " (" + std::to_string(a.count) + " elements of " + std::to_string(elem_bytes) +
              " bytes from byte " + std::to_string(a.byteOffset) + ", stride " +
              std::to_string(stride) + ") reaches past the end of bufferView " +
              std::to_string(a.bufferView) + " (" + std::to_string(v.byteLength) + " bytes)");
  return {data.data() + v.byteOffset + a.byteOffset, a.count, stride};
}

std::vector<Eigen::Vector3f> read_positions(const tinygltf::Model& model, int index,
                                            const std::string& what) {
  if (index >= 0 && static_cast<std::size_t>(index) < model.accessors.size()) {
    const tinygltf::Accessor& a = model.accessors[static_cast<std::size_t>(index)];
    if (a.type != TINYGLTF_TYPE_VEC3 || a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT ||
        a.normalized)
      unsupported(what + " (accessor " + std::to_string(index) + ") is not float VEC3 (type " +
                  std::to_string(a.type) + ", componentType " + std::to_string(a.componentType) +
                  (a.normalized ? ", normalized" : "") +
                  "); prt reads float positions only (no KHR_mesh_quantization)");
  }
  const Elements e = elements(model, index, 3 * sizeof(float), what);
  std::vector<Eigen::Vector3f> out(e.count);
  for (std::size_t i = 0; i < e.count; ++i) std::memcpy(out[i].data(), e.first + i * e.stride, 12);
  return out;
}

// COLOR_0 of `count` vertices: rgb of float VEC3 / VEC4 or normalized unsigned byte / short.
std::vector<Eigen::Vector3d> read_colours(const tinygltf::Model& model, int index,
                                          std::size_t count, const std::string& what) {
  if (index < 0 || static_cast<std::size_t>(index) >= model.accessors.size())
    malformed(what + " refers to accessor " + std::to_string(index) + ", which does not exist");
  const tinygltf::Accessor& a = model.accessors[static_cast<std::size_t>(index)];
  const int n = a.type == TINYGLTF_TYPE_VEC3 ? 3 : a.type == TINYGLTF_TYPE_VEC4 ? 4 : 0;
  std::size_t bytes = 0;
  double scale = 1;
  if (a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT && !a.normalized) {
    bytes = 4;
  } else if (a.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && a.normalized) {
    bytes = 1;
    scale = 1.0 / 255.0;
  } else if (a.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT && a.normalized) {
    bytes = 2;
    scale = 1.0 / 65535.0;
  }
  if (n == 0 || bytes == 0)
    unsupported(what + " (accessor " + std::to_string(index) +
                ") is not VEC3 or VEC4 of float or normalized unsigned byte or short");
  const Elements e = elements(model, index, bytes * static_cast<std::size_t>(n), what);
  if (e.count != count)
    malformed(what + " has " + std::to_string(e.count) + " entries for " + std::to_string(count) +
              " vertices");
  std::vector<Eigen::Vector3d> out(count);
  for (std::size_t i = 0; i < count; ++i)
    for (int c = 0; c < 3; ++c) {
      const unsigned char* p = e.first + i * e.stride + static_cast<std::size_t>(c) * bytes;
      if (bytes == 4) {
        float f;
        std::memcpy(&f, p, 4);
        out[i][c] = f;
      } else {
        out[i][c] = scale * (bytes == 1 ? p[0] : p[0] | (p[1] << 8));
      }
    }
  return out;
}

// The rgb of a material's baseColorFactor (1 without a material).
Eigen::Vector3d base_colour_factor(const tinygltf::Model& model, int material) {
  if (material < 0 || static_cast<std::size_t>(material) >= model.materials.size())
    return Eigen::Vector3d::Ones();
  const std::vector<double>& f =
      model.materials[static_cast<std::size_t>(material)].pbrMetallicRoughness.baseColorFactor;
  return f.size() >= 3 ? Eigen::Vector3d(f[0], f[1], f[2]) : Eigen::Vector3d::Ones();
}

std::vector<std::uint64_t> read_indices(const tinygltf::Model& model, int index,
                                        const std::string& what) {
  std::size_t bytes = 0;
  if (index >= 0 && static_cast<std::size_t>(index) < model.accessors.size()) {
    const tinygltf::Accessor& a = model.accessors[static_cast<std::size_t>(index)];
    switch (a.componentType) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: bytes = 1; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: bytes = 2; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: bytes = 4; break;
      default:
        malformed(what + " (accessor " + std::to_string(index) + ") has componentType " +
                  std::to_string(a.componentType) +
                  ", which glTF does not allow for indices (only unsigned byte 5121, unsigned "
                  "short 5123 and unsigned int 5125)");
    }
    if (a.type != TINYGLTF_TYPE_SCALAR)
      malformed(what + " (accessor " + std::to_string(index) + ") is not SCALAR");
  }
  const Elements e = elements(model, index, bytes, what);
  std::vector<std::uint64_t> out(e.count);
  for (std::size_t i = 0; i < e.count; ++i) {
    const unsigned char* p = e.first + i * e.stride;
    std::uint64_t v = 0;
    for (std::size_t b = bytes; b-- > 0;) v = (v << 8) | p[b];  // little-endian
    out[i] = v;
  }
  return out;
}

// ---- Nodes ---------------------------------------------------------------------------------------

Eigen::Matrix4d local_matrix(const tinygltf::Node& n, std::size_t index) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const std::string name = "node " + std::to_string(index);
  if (!n.matrix.empty()) {
    if (n.matrix.size() != 16)
      malformed(name + " has a matrix of " + std::to_string(n.matrix.size()) + " numbers");
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r)
        m(r, c) = n.matrix[static_cast<std::size_t>(4 * c + r)];  // column-major
    return m;
  }
  if (!n.translation.empty()) {
    if (n.translation.size() != 3)
      malformed(name + " has a translation of " + std::to_string(n.translation.size()) +
                " numbers");
    m.block<3, 1>(0, 3) = Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]);
  }
  Eigen::Matrix3d rs = Eigen::Matrix3d::Identity();
  if (!n.rotation.empty()) {
    if (n.rotation.size() != 4)
      malformed(name + " has a rotation of " + std::to_string(n.rotation.size()) + " numbers");
    // glTF stores (x, y, z, w); Eigen's constructor takes (w, x, y, z).
    rs = Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2])
             .normalized()
             .toRotationMatrix();
  }
  if (!n.scale.empty()) {
    if (n.scale.size() != 3)
      malformed(name + " has a scale of " + std::to_string(n.scale.size()) + " numbers");
    rs = rs * Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]).asDiagonal();
  }
  m.block<3, 3>(0, 0) = rs;
  return m;
}

// The world transform of the one node instancing mesh 0, or nullopt (with the count in *nodes).
std::optional<Eigen::Matrix4d> instance_transform(const tinygltf::Model& model,
                                                  std::size_t* nodes) {
  const std::size_t n = model.nodes.size();
  std::vector<long> parent(n, -1);
  std::vector<std::size_t> instances;
  for (std::size_t i = 0; i < n; ++i) {
    if (model.nodes[i].mesh == 0) instances.push_back(i);
    for (int c : model.nodes[i].children) {
      if (c < 0 || static_cast<std::size_t>(c) >= n)
        malformed("node " + std::to_string(i) + " has child " + std::to_string(c) +
                  ", but the file has " + std::to_string(n) + " nodes");
      if (parent[static_cast<std::size_t>(c)] >= 0)
        malformed("node " + std::to_string(c) + " has two parents");
      parent[static_cast<std::size_t>(c)] = static_cast<long>(i);
    }
  }
  *nodes = instances.size();
  if (instances.size() != 1) return std::nullopt;
  Eigen::Matrix4d world = Eigen::Matrix4d::Identity();
  std::size_t steps = 0;
  for (long i = static_cast<long>(instances[0]); i >= 0; i = parent[static_cast<std::size_t>(i)]) {
    if (++steps > n) malformed("the node hierarchy has a cycle");
    world =
        local_matrix(model.nodes[static_cast<std::size_t>(i)], static_cast<std::size_t>(i)) * world;
  }
  if (!world.allFinite())
    malformed("the transform of node " + std::to_string(instances[0]) + " is not finite");
  return world;
}

// ---- The mesh ------------------------------------------------------------------------------------

std::string mode_name(int mode) {
  switch (mode) {
    case TINYGLTF_MODE_POINTS: return "points";
    case TINYGLTF_MODE_LINE: return "lines";
    case TINYGLTF_MODE_LINE_LOOP: return "a line loop";
    case TINYGLTF_MODE_LINE_STRIP: return "a line strip";
    default: return "mode " + std::to_string(mode);
  }
}

PolygonSoup mesh_soup(const tinygltf::Model& model, ValidationReport& r, FileColour* colour) {
  if (model.meshes.empty()) refuse("empty", "the file holds no mesh");
  if (model.meshes.size() > 1)
    unsupported("the file holds " + std::to_string(model.meshes.size()) +
                " meshes; prt bakes one mesh per file (join them into one mesh first)");
  const tinygltf::Mesh& mesh = model.meshes[0];

  PolygonSoup soup;
  struct Pending {
    std::size_t offset, count;           // the primitive's vertices in soup.positions
    std::vector<std::uint64_t> corners;  // triangle corners, 3 per triangle, primitive-local
  };
  std::vector<Pending> pending;
  std::map<int, std::size_t> offset_of;  // POSITION accessor -> first vertex
  std::vector<Eigen::Vector3d> colours;   // per soup vertex: COLOR_0 x baseColorFactor
  bool coloured = false;
  for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
    const tinygltf::Primitive& p = mesh.primitives[pi];
    const std::string name = "primitive " + std::to_string(pi);
    const int mode = p.mode < 0 ? TINYGLTF_MODE_TRIANGLES : p.mode;
    if (mode <= TINYGLTF_MODE_LINE_STRIP)
      unsupported(name + " of the mesh is " + mode_name(mode) +
                  "; prt reads triangle primitives only");
    if (mode > TINYGLTF_MODE_TRIANGLE_FAN)
      malformed(name + " has the unknown mode " + std::to_string(mode));
    const auto pos = p.attributes.find("POSITION");
    if (pos == p.attributes.end()) malformed(name + " has no POSITION attribute");
    auto [it, fresh] = offset_of.try_emplace(pos->second, soup.positions.size());
    std::size_t count = 0;
    if (fresh) {
      const std::vector<Eigen::Vector3f> v =
          read_positions(model, pos->second, name + "'s POSITION");
      soup.positions.insert(soup.positions.end(), v.begin(), v.end());
      count = v.size();
      const Eigen::Vector3d factor = base_colour_factor(model, p.material);
      std::vector<Eigen::Vector3d> c(count, factor);
      coloured = coloured || factor != Eigen::Vector3d::Ones();
      if (const auto col = p.attributes.find("COLOR_0"); col != p.attributes.end()) {
        const std::vector<Eigen::Vector3d> v0 =
            read_colours(model, col->second, count, name + "'s COLOR_0");
        for (std::size_t i = 0; i < count; ++i) c[i] = c[i].cwiseProduct(v0[i]);
        coloured = true;
      }
      colours.insert(colours.end(), c.begin(), c.end());
    } else {
      count = model.accessors[static_cast<std::size_t>(pos->second)].count;
    }
    std::vector<std::uint64_t> index;
    if (p.indices >= 0) {
      index = read_indices(model, p.indices, name + "'s indices");
    } else {
      index.resize(count);
      for (std::size_t i = 0; i < count; ++i) index[i] = i;
    }
    Pending& out = pending.emplace_back(Pending{it->second, count, {}});
    const std::size_t n = index.size();
    if (mode == TINYGLTF_MODE_TRIANGLES) {
      if (n % 3 != 0)
        malformed(name + " has " + std::to_string(n) + " indices, not a multiple of 3");
      out.corners = std::move(index);
    } else {
      // The spec's unrolling: strip triangle i is (v_i, v_{i+1+i%2}, v_{i+2-i%2}), fan triangle i
      // is (v_{i+1}, v_{i+2}, v_0).
      for (std::size_t i = 0; i + 2 < n; ++i) {
        if (mode == TINYGLTF_MODE_TRIANGLE_STRIP)
          out.corners.insert(out.corners.end(),
                             {index[i], index[i + 1 + i % 2], index[i + 2 - i % 2]});
        else
          out.corners.insert(out.corners.end(), {index[i + 1], index[i + 2], index[0]});
      }
    }
  }

  std::size_t instances = 0;
  const std::optional<Eigen::Matrix4d> world = instance_transform(model, &instances);
  bool flip = false;
  if (world) {
    for (Eigen::Vector3f& p : soup.positions)
      p = (world->block<3, 3>(0, 0) * p.cast<double>() + world->block<3, 1>(0, 3)).cast<float>();
    flip = world->block<3, 3>(0, 0).determinant() < 0;
  } else if (instances > 1) {
    r.add("instanced-mesh", Severity::Warning, instances,
          "the mesh is instanced by " + std::to_string(instances) +
              " nodes; it is read once, in its own coordinates (no node transform applied)");
  }

  // An index past its primitive's vertices stays out of range in the soup: V + (its distance
  // past them) when the offset would land inside another primitive's vertices (with one
  // primitive, the file's own index).
  const std::uint64_t total = soup.positions.size();
  for (const Pending& p : pending) {
    for (std::size_t t = 0; t + 2 < p.corners.size(); t += 3) {
      std::vector<std::int64_t>& face = soup.faces.emplace_back();
      for (int k = 0; k < 3; ++k) {
        const std::uint64_t i = p.corners[t + static_cast<std::size_t>(flip ? 2 - k : k)];
        const std::uint64_t shifted =
            i < p.count ? p.offset + i
                        : (p.offset + i >= total ? p.offset + i : total + (i - p.count));
        face.push_back(static_cast<std::int64_t>(shifted));
      }
    }
  }
  if (colour && coloured) {
    colour->vertex_colours = std::move(colours);
    colour->coloured = colour->vertex_colours.size();
    colour->colour_type = "float";  // linear, as the spec defines both
  }
  return soup;
}

}  // namespace

PolygonSoup read_gltf_soup(const std::string& path, const std::string& bytes, bool binary,
                           ValidationReport* issues, FileColour* colour) {
  PRT_CHECK(issues != nullptr);
  try {
    const tinygltf::Model model = parse(path, bytes, binary);
    check_extensions(model);
    return mesh_soup(model, *issues, colour);
  } catch (const Refusal& refusal) {
    issues->add(refusal.code, Severity::Fatal, 1, refusal.message);
    return {};
  }
}

}  // namespace prt
