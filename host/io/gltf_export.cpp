#include "host/io/gltf_export.h"

#include "host/core/error.h"
#include "host/io/atomic_file.h"
#include "host/mesh/tiny_gltf.h"  // implementation in host/mesh/tiny_gltf.cpp

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <sstream>
#include <vector>

namespace prt {
namespace {

constexpr int kArrayBuffer = 34962;         // GL_ARRAY_BUFFER: vertex attributes
constexpr int kElementArrayBuffer = 34963;  // GL_ELEMENT_ARRAY_BUFFER: indices
// Cluster ids up to this count are written as unsigned short, beyond as float (exact below 2^24).
constexpr std::size_t kMaxShortClusters = 65536;
constexpr std::size_t kMaxFloatClusters = std::size_t{1} << 24;

// Appends a tightly packed bufferView (4-byte aligned in the one buffer) and an accessor over it.
class Builder {
 public:
  explicit Builder(tinygltf::Model& model) : model_(model) { model_.buffers.emplace_back(); }

  // stride 0: tightly packed (no byteStride).
  int add(const void* data, std::size_t bytes, std::size_t count, int component, int type,
          int target, std::size_t stride = 0) {
    std::vector<unsigned char>& buffer = model_.buffers[0].data;
    buffer.resize((buffer.size() + 3) / 4 * 4, 0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = buffer.size();
    view.byteLength = bytes;
    view.target = target;
    view.byteStride = stride;
    const auto* p = static_cast<const unsigned char*>(data);
    buffer.insert(buffer.end(), p, p + bytes);
    model_.bufferViews.push_back(view);
    tinygltf::Accessor a;
    a.bufferView = static_cast<int>(model_.bufferViews.size() - 1);
    a.byteOffset = 0;
    a.componentType = component;
    a.type = type;
    a.count = count;
    model_.accessors.push_back(a);
    return static_cast<int>(model_.accessors.size() - 1);
  }
  int add_floats(const std::vector<float>& v, std::size_t count, int type, int target) {
    return add(v.data(), v.size() * sizeof(float), count, TINYGLTF_COMPONENT_TYPE_FLOAT, type,
               target);
  }

 private:
  tinygltf::Model& model_;
};

std::vector<float> flatten(const std::vector<Eigen::Vector3f>& v) {
  std::vector<float> out;
  out.reserve(3 * v.size());
  for (const Eigen::Vector3f& x : v) out.insert(out.end(), {x.x(), x.y(), x.z()});
  return out;
}

tinygltf::Value integer(std::size_t v) { return tinygltf::Value(static_cast<int>(v)); }
tinygltf::Value text(std::string s) { return tinygltf::Value(std::move(s)); }

}  // namespace

std::string gltf_weight_attribute(int group) { return "_PCA_WEIGHTS_" + std::to_string(group); }

std::string encode_cpca_gltf(const CpcaFile& file, const std::string& subject) {
  const CpcaHeader& h = file.header;
  const Mesh& mesh = file.mesh;
  const cpca::Model& m = file.model;
  const std::size_t V = mesh.positions.size(), T = mesh.triangles.size();
  if (V == 0 || T == 0)
    throw InputError(subject, "has no vertex or no triangle; a glTF mesh needs both");
  const std::size_t K = m.clusters, M = static_cast<std::size_t>(m.max_pca), D = h.dims();
  PRT_CHECK(mesh.has_frames() && m.points == V && m.dims == D && m.assignment.size() == V &&
            m.weights.size() == V * M && m.means.size() == K * D && m.basis.size() == K * M * D &&
            m.pca_count.size() == K && K <= kMaxFloatClusters);
  PRT_CHECK(K <= static_cast<std::size_t>(std::numeric_limits<int>::max()) &&
            V <= static_cast<std::size_t>(std::numeric_limits<int>::max()));

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "prt export --gltf";
  Builder b(model);

  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  const int position = b.add_floats(flatten(mesh.positions), V, TINYGLTF_TYPE_VEC3, kArrayBuffer);
  {
    // POSITION needs its bounds (glTF 2.0, 3.7.2.1).
    Eigen::Vector3f lo = mesh.positions[0], hi = mesh.positions[0];
    for (const Eigen::Vector3f& p : mesh.positions) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    model.accessors[static_cast<std::size_t>(position)].minValues = {lo.x(), lo.y(), lo.z()};
    model.accessors[static_cast<std::size_t>(position)].maxValues = {hi.x(), hi.y(), hi.z()};
  }
  prim.attributes["POSITION"] = position;
  prim.attributes["NORMAL"] =
      b.add_floats(flatten(mesh.normals), V, TINYGLTF_TYPE_VEC3, kArrayBuffer);
  {
    // glTF's TANGENT is (t, w) with bitangent = w cross(normal, t); the frames are right-handed
    // (host/mesh/mesh.h), so w = +1. _BITANGENT carries the stored bitangent exactly.
    std::vector<float> tangent;
    tangent.reserve(4 * V);
    for (const Eigen::Vector3f& t : mesh.tangents)
      tangent.insert(tangent.end(), {t.x(), t.y(), t.z(), 1.0f});
    prim.attributes["TANGENT"] = b.add_floats(tangent, V, TINYGLTF_TYPE_VEC4, kArrayBuffer);
  }
  prim.attributes["_BITANGENT"] =
      b.add_floats(flatten(mesh.bitangents), V, TINYGLTF_TYPE_VEC3, kArrayBuffer);
  if (K <= kMaxShortClusters) {
    // A vertex attribute's elements start on 4-byte boundaries (glTF 2.0, 3.6.2.4): each 2-byte
    // id is followed by 2 zero bytes, byteStride 4.
    std::vector<std::uint16_t> ids(2 * V, 0);
    for (std::size_t p = 0; p < V; ++p) ids[2 * p] = static_cast<std::uint16_t>(m.assignment[p]);
    prim.attributes["_CLUSTER"] =
        b.add(ids.data(), ids.size() * sizeof(std::uint16_t), V,
              TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_SCALAR, kArrayBuffer, 4);
  } else {
    std::vector<float> ids(m.assignment.begin(), m.assignment.end());
    prim.attributes["_CLUSTER"] = b.add_floats(ids, V, TINYGLTF_TYPE_SCALAR, kArrayBuffer);
  }
  const std::size_t groups = (M + 3) / 4;
  tinygltf::Value::Array weight_names;
  for (std::size_t g = 0; g < groups; ++g) {
    std::vector<float> w(4 * V, 0.0f);
    for (std::size_t p = 0; p < V; ++p)
      for (std::size_t e = 0; e < 4 && 4 * g + e < M; ++e)
        w[4 * p + e] = m.weights[p * M + 4 * g + e];
    const std::string name = gltf_weight_attribute(static_cast<int>(g));
    prim.attributes[name] = b.add_floats(w, V, TINYGLTF_TYPE_VEC4, kArrayBuffer);
    weight_names.push_back(text(name));
  }
  {
    std::vector<std::uint32_t> indices;
    indices.reserve(3 * T);
    for (const auto& t : mesh.triangles) indices.insert(indices.end(), t.begin(), t.end());
    prim.indices =
        b.add(indices.data(), indices.size() * sizeof(std::uint32_t), 3 * T,
              TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, kElementArrayBuffer);
  }
  // The cluster constants: plain data (no target), laid out as the .cpca stores them.
  const int means = b.add_floats(m.means, K * D, TINYGLTF_TYPE_SCALAR, 0);
  const int basis = M > 0 ? b.add_floats(m.basis, K * M * D, TINYGLTF_TYPE_SCALAR, 0) : -1;
  model.accessors[static_cast<std::size_t>(means)].name = "prt_cpca_means";
  if (basis >= 0) model.accessors[static_cast<std::size_t>(basis)].name = "prt_cpca_basis";

  tinygltf::Value::Array pca_counts;
  for (int n : m.pca_count) pca_counts.push_back(tinygltf::Value(n));
  tinygltf::Value::Object cpca;
  cpca["layout_version"] = tinygltf::Value(kGltfCpcaLayoutVersion);
  cpca["kind"] = text(to_string(h.kind));
  cpca["channels"] = integer(h.channels);
  cpca["rows"] = integer(h.rows());
  cpca["cols"] = integer(h.cols());
  cpca["light_order"] = integer(h.light_order);
  cpca["exit_order"] = integer(h.exit_order);
  cpca["up"] = text(std::string(1, h.up));
  cpca["material"] = text(h.material);
  cpca["clusters"] = integer(K);
  cpca["max_pca"] = integer(M);
  cpca["pca_counts"] = tinygltf::Value(std::move(pca_counts));
  cpca["means"] = tinygltf::Value(means);
  cpca["basis"] = tinygltf::Value(basis);
  cpca["means_index"] = text("((k * channels + c) * rows + r) * cols + j");
  cpca["basis_index"] = text("(((k * max_pca + i) * channels + c) * rows + r) * cols + j");
  cpca["cluster_attribute"] = text("_CLUSTER");
  cpca["weight_attributes"] = tinygltf::Value(std::move(weight_names));
  cpca["bitangent_attribute"] = text("_BITANGENT");
  cpca["frame"] = text("rows are SH in the vertex frame (TANGENT.xyz, _BITANGENT, NORMAL)");
  cpca["lighting"] = text("cols SH coefficients per colour channel, in the world frame");
  tinygltf::Value::Object extras;
  extras["prt_cpca"] = tinygltf::Value(std::move(cpca));

  tinygltf::Mesh gmesh;
  gmesh.name = "prt";
  gmesh.primitives.push_back(std::move(prim));
  gmesh.extras = tinygltf::Value(std::move(extras));
  model.meshes.push_back(std::move(gmesh));
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  model.buffers[0].data.resize((model.buffers[0].data.size() + 3) / 4 * 4, 0);

  std::ostringstream out(std::ios::binary);
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, out, false, true) || !out)
    throw InputError(subject, "tinygltf could not encode the glTF file");
  return std::move(out).str();
}

void export_cpca_gltf(const CpcaFile& file, const std::string& path) {
  const std::string bytes = encode_cpca_gltf(file, path);
  write_file_atomically(path, bytes.data(), bytes.size());
}

}  // namespace prt
