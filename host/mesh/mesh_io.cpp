#include "host/mesh/mesh_io.h"

#include "host/core/error.h"
#include "host/mesh/mesh_census.h"
#include "host/mesh/mesh_gltf.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <optional>
#include <sstream>
#include <string_view>
#include <unistd.h>

namespace prt {
namespace {

namespace fs = std::filesystem;
namespace OM = OpenMesh;

// ---------------------------------------------------------------------------------------------
// Paths

std::string extension_of(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  if (!ext.empty() && ext[0] == '.') ext.erase(0, 1);
  return lower(ext);
}

// ---------------------------------------------------------------------------------------------
// OpenMesh side

// Records what OpenMesh's readers produce, as they produce it: no halfedge structure, so no
// face is rejected and out-of-range indices survive to be reported.
class SoupImporter final : public OM::IO::BaseImporter {
 public:
  SoupImporter(PolygonSoup& soup, FileColour& colour) : soup_(soup), colour_(colour) {}

  OM::VertexHandle add_vertex(const OM::Vec3f& p) override {
    soup_.positions.emplace_back(p[0], p[1], p[2]);
    return OM::VertexHandle(static_cast<int>(soup_.positions.size() - 1));
  }
  OM::VertexHandle add_vertex() override { return add_vertex(OM::Vec3f(0.0f, 0.0f, 0.0f)); }
  OM::FaceHandle add_face(const VHandles& indices) override {
    std::vector<std::int64_t>& face = soup_.faces.emplace_back();
    face.reserve(indices.size());
    for (const OM::VertexHandle& v : indices) face.push_back(v.idx());
    return OM::FaceHandle(static_cast<int>(soup_.faces.size() - 1));
  }
  void set_point(OM::VertexHandle v, const OM::Vec3f& p) override {
    if (v.idx() >= 0 && static_cast<std::size_t>(v.idx()) < soup_.positions.size())
      soup_.positions[static_cast<std::size_t>(v.idx())] = Eigen::Vector3f(p[0], p[1], p[2]);
  }
  std::size_t n_vertices() const override { return soup_.positions.size(); }
  std::size_t n_faces() const override { return soup_.faces.size(); }
  std::size_t n_edges() const override { return 0; }

  void set_texcoord(OM::VertexHandle v, const OM::Vec2f& t) override {
    if (v.idx() < 0) return;
    const std::size_t i = static_cast<std::size_t>(v.idx());
    if (colour_.vertex_uvs.size() <= i) colour_.vertex_uvs.resize(i + 1, no_uv());
    colour_.vertex_uvs[i] = Eigen::Vector2f(t[0], t[1]);
  }
  // OBJ: the texture coordinates of every corner of face f, in its corners' order.
  void add_face_texcoords(OM::FaceHandle f, OM::VertexHandle,
                          const std::vector<OM::Vec2f>& uvs) override {
    if (f.idx() < 0) return;
    const std::size_t i = static_cast<std::size_t>(f.idx());
    if (colour_.corner_uvs.size() <= i) colour_.corner_uvs.resize(i + 1);
    colour_.corner_uvs[i].clear();
    for (const OM::Vec2f& t : uvs) colour_.corner_uvs[i].emplace_back(t[0], t[1]);
  }
  void add_texture_information(int, std::string name) override {
    if (colour_.texture.empty()) colour_.texture = std::string(trim(name));
  }
  // A vertex that never got texture coordinates (NaN: host/io/vertex_albedo.h refuses it).
  static Eigen::Vector2f no_uv() {
    return Eigen::Vector2f::Constant(std::numeric_limits<float>::quiet_NaN());
  }

  // Halfedge-level input is only used by OpenMesh's own .om format, which we do not accept;
  // the other attributes (normals, face colours, status) are not part of the pipeline. Vertex
  // colours come from the census (OpenMesh's PLY reader rounds float ones to 8 bits, its OBJ
  // reader passes them only for vertices of faces).
  OM::HalfedgeHandle add_edge(OM::VertexHandle, OM::VertexHandle) override {
    return OM::HalfedgeHandle();
  }
  OM::FaceHandle add_face(OM::HalfedgeHandle) override { return OM::FaceHandle(); }
  void add_face_texcoords(OM::FaceHandle, OM::VertexHandle,
                          const std::vector<OM::Vec3f>&) override {}
  void set_face_texindex(OM::FaceHandle, int) override {}
  void set_halfedge(OM::VertexHandle, OM::HalfedgeHandle) override {}
  void set_normal(OM::VertexHandle, const OM::Vec3f&) override {}
  void set_normal(OM::VertexHandle, const OM::Vec3d&) override {}
  void set_color(OM::VertexHandle, const OM::Vec3uc&) override {}
  void set_color(OM::VertexHandle, const OM::Vec4uc&) override {}
  void set_status(OM::VertexHandle, const OM::Attributes::StatusInfo&) override {}
  void set_next(OM::HalfedgeHandle, OM::HalfedgeHandle) override {}
  void set_face(OM::HalfedgeHandle, OM::FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(OM::HalfedgeHandle, const OM::Vec2f&) override {}
  void set_color(OM::VertexHandle, const OM::Vec3f&) override {}
  void set_color(OM::VertexHandle, const OM::Vec4f&) override {}
  void set_texcoord(OM::VertexHandle, const OM::Vec3f&) override {}
  void set_texcoord(OM::HalfedgeHandle, const OM::Vec3f&) override {}
  void set_status(OM::HalfedgeHandle, const OM::Attributes::StatusInfo&) override {}
  void set_color(OM::EdgeHandle, const OM::Vec3uc&) override {}
  void set_color(OM::EdgeHandle, const OM::Vec4uc&) override {}
  void set_color(OM::EdgeHandle, const OM::Vec3f&) override {}
  void set_color(OM::EdgeHandle, const OM::Vec4f&) override {}
  void set_status(OM::EdgeHandle, const OM::Attributes::StatusInfo&) override {}
  void set_normal(OM::FaceHandle, const OM::Vec3f&) override {}
  void set_normal(OM::FaceHandle, const OM::Vec3d&) override {}
  void set_color(OM::FaceHandle, const OM::Vec3uc&) override {}
  void set_color(OM::FaceHandle, const OM::Vec4uc&) override {}
  void set_color(OM::FaceHandle, const OM::Vec3f&) override {}
  void set_color(OM::FaceHandle, const OM::Vec4f&) override {}
  void set_status(OM::FaceHandle, const OM::Attributes::StatusInfo&) override {}

 private:
  PolygonSoup& soup_;
  FileColour& colour_;
};

// Presents a Mesh to OpenMesh's writers without building a halfedge mesh (which would reject
// non-manifold faces that we want to write as they are).
template <class V>
V zero() {
  V v;
  v.vectorize(0);
  return v;
}

class MeshExporter final : public OM::IO::BaseExporter {
 public:
  explicit MeshExporter(const Mesh& mesh) : mesh_(mesh) {}

  OM::Vec3f point(OM::VertexHandle v) const override {
    const Eigen::Vector3f& p = mesh_.positions[index(v)];
    return OM::Vec3f(p.x(), p.y(), p.z());
  }
  OM::Vec3d pointd(OM::VertexHandle v) const override { return OM::Vec3d(point(v)); }
  bool is_point_double() const override { return false; }
  OM::Vec3f normal(OM::VertexHandle v) const override {
    if (!mesh_.has_frames()) return OM::Vec3f(0.0f, 0.0f, 0.0f);
    const Eigen::Vector3f& n = mesh_.normals[index(v)];
    return OM::Vec3f(n.x(), n.y(), n.z());
  }
  OM::Vec3d normald(OM::VertexHandle v) const override { return OM::Vec3d(normal(v)); }
  bool is_normal_double() const override { return false; }
  unsigned int get_vhandles(OM::FaceHandle f, std::vector<OM::VertexHandle>& out) const override {
    out.clear();
    for (std::uint32_t v : mesh_.triangles[index(f)]) out.emplace_back(static_cast<int>(v));
    return 3;
  }
  OM::Vec3f normal(OM::FaceHandle f) const override {
    const auto& t = mesh_.triangles[index(f)];
    const Eigen::Vector3f n = (mesh_.positions[t[1]] - mesh_.positions[t[0]])
                                  .cross(mesh_.positions[t[2]] - mesh_.positions[t[0]])
                                  .normalized();
    return OM::Vec3f(n.x(), n.y(), n.z());
  }
  OM::Vec3d normald(OM::FaceHandle f) const override { return OM::Vec3d(normal(f)); }
  std::size_t n_vertices() const override { return mesh_.positions.size(); }
  std::size_t n_faces() const override { return mesh_.triangles.size(); }
  std::size_t n_edges() const override { return 0; }  // only informative (OFF header)
  bool is_triangle_mesh() const override { return true; }
  bool has_vertex_normals() const override { return mesh_.has_frames(); }
  bool has_face_normals() const override { return true; }
  // The PLY writer lists the kernel's custom properties without checking for a kernel: give it
  // an empty one.
  const OM::BaseKernel* kernel() override { return &no_properties_; }

  // Attributes the pipeline does not carry.
  OM::Vec3uc color(OM::VertexHandle) const override { return zero<OM::Vec3uc>(); }
  OM::Vec4uc colorA(OM::VertexHandle) const override { return zero<OM::Vec4uc>(); }
  OM::Vec3ui colori(OM::VertexHandle) const override { return zero<OM::Vec3ui>(); }
  OM::Vec4ui colorAi(OM::VertexHandle) const override { return zero<OM::Vec4ui>(); }
  OM::Vec3f colorf(OM::VertexHandle) const override { return zero<OM::Vec3f>(); }
  OM::Vec4f colorAf(OM::VertexHandle) const override { return zero<OM::Vec4f>(); }
  OM::Vec2f texcoord(OM::VertexHandle) const override { return zero<OM::Vec2f>(); }
  OM::Vec2f texcoord(OM::HalfedgeHandle) const override { return zero<OM::Vec2f>(); }
  OM::Attributes::StatusInfo status(OM::VertexHandle) const override { return {}; }
  OM::HalfedgeHandle getHeh(OM::FaceHandle, OM::VertexHandle) const override {
    return OM::HalfedgeHandle();
  }
  unsigned int get_face_texcoords(std::vector<OM::Vec2f>&) const override { return 0; }
  OM::Vec3uc color(OM::FaceHandle) const override { return zero<OM::Vec3uc>(); }
  OM::Vec4uc colorA(OM::FaceHandle) const override { return zero<OM::Vec4uc>(); }
  OM::Vec3ui colori(OM::FaceHandle) const override { return zero<OM::Vec3ui>(); }
  OM::Vec4ui colorAi(OM::FaceHandle) const override { return zero<OM::Vec4ui>(); }
  OM::Vec3f colorf(OM::FaceHandle) const override { return zero<OM::Vec3f>(); }
  OM::Vec4f colorAf(OM::FaceHandle) const override { return zero<OM::Vec4f>(); }
  OM::Attributes::StatusInfo status(OM::FaceHandle) const override { return {}; }
  OM::Vec3uc color(OM::EdgeHandle) const override { return zero<OM::Vec3uc>(); }
  OM::Vec4uc colorA(OM::EdgeHandle) const override { return zero<OM::Vec4uc>(); }
  OM::Vec3ui colori(OM::EdgeHandle) const override { return zero<OM::Vec3ui>(); }
  OM::Vec4ui colorAi(OM::EdgeHandle) const override { return zero<OM::Vec4ui>(); }
  OM::Vec3f colorf(OM::EdgeHandle) const override { return zero<OM::Vec3f>(); }
  OM::Vec4f colorAf(OM::EdgeHandle) const override { return zero<OM::Vec4f>(); }
  OM::Attributes::StatusInfo status(OM::EdgeHandle) const override { return {}; }
  int get_halfedge_id(OM::VertexHandle) override { return -1; }
  int get_halfedge_id(OM::FaceHandle) override { return -1; }
  int get_next_halfedge_id(OM::HalfedgeHandle) override { return -1; }
  int get_to_vertex_id(OM::HalfedgeHandle) override { return -1; }
  int get_face_id(OM::HalfedgeHandle) override { return -1; }
  OM::Attributes::StatusInfo status(OM::HalfedgeHandle) const override { return {}; }

 private:
  template <class Handle>
  static std::size_t index(Handle h) {
    return static_cast<std::size_t>(h.idx());
  }
  const Mesh& mesh_;
  OM::BaseKernel no_properties_;
};

const char* const kFormats = ".obj, .ply, .off or .stl";                   // written
const char* const kReadFormats = ".obj, .ply, .off, .stl, .gltf or .glb";  // read

bool known_format(const std::string& ext) {
  return ext == "obj" || ext == "ply" || ext == "off" || ext == "stl";
}
bool gltf_format(const std::string& ext) { return ext == "gltf" || ext == "glb"; }

std::optional<std::string> read_whole_file(const std::string& path, std::string& problem) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) {
    problem = "cannot open the file (it does not exist)";
    return std::nullopt;
  }
  if (fs::is_directory(st)) {
    problem = "cannot read the file (it is a directory)";
    return std::nullopt;
  }
  // A FIFO would block the read forever and a device (/dev/zero) never ends.
  if (!fs::is_regular_file(st)) {
    problem = "cannot read the file (it is not a regular file: a FIFO, device or socket)";
    return std::nullopt;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    problem = "cannot open the file (" + std::string(std::strerror(errno)) + ")";
    return std::nullopt;
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) {
    problem = "cannot read the file";
    return std::nullopt;
  }
  return std::move(buffer).str();
}

// The report of a file and, when it has no fatal issue, its soup.
ValidationReport inspect(const std::string& path, PolygonSoup& soup,
                         FileColour* colour = nullptr) {
  ValidationReport file_issues;
  soup = read_polygon_soup(path, &file_issues, colour);
  if (file_issues.has_fatal()) return file_issues;
  ValidationReport report = validate(soup);
  for (ValidationIssue& issue : file_issues.issues)
    report.add(std::move(issue.code), issue.severity, issue.count, std::move(issue.message));
  return report;
}

}  // namespace

namespace detail {

std::mutex& openmesh_mutex() {
  static std::mutex m;
  return m;
}

namespace {
OM::mostream& log_stream(int s) { return s == 0 ? omerr() : s == 1 ? omlog() : omout(); }
std::ostream& log_target(int t) { return t == 0 ? std::cerr : t == 1 ? std::clog : std::cout; }
}  // namespace

struct OpenMeshLogCapture::State {
  std::ostringstream text;
  bool detached[3][3] = {};  // [OpenMesh stream][standard stream] was connected before
};

OpenMeshLogCapture::OpenMeshLogCapture() : state_(std::make_unique<State>()) {
  for (int s = 0; s < 3; ++s) {
    for (int t = 0; t < 3; ++t) state_->detached[s][t] = log_stream(s).disconnect(log_target(t));
    log_stream(s).connect(state_->text);
  }
}

OpenMeshLogCapture::~OpenMeshLogCapture() {
  for (int s = 0; s < 3; ++s) {
    log_stream(s).flush();
    log_stream(s).disconnect(state_->text);
    for (int t = 0; t < 3; ++t)
      if (state_->detached[s][t]) log_stream(s).connect(log_target(t));
  }
}

std::string OpenMeshLogCapture::text() const {
  for (int s = 0; s < 3; ++s) log_stream(s).flush();
  std::string out;
  for (char ch : state_->text.str()) out += (ch == '\n' ? ' ' : ch);
  return std::string(trim(out));
}

}  // namespace detail

PolygonSoup read_polygon_soup(const std::string& path, ValidationReport* file_issues,
                              FileColour* colour_out) {
  PRT_CHECK(file_issues != nullptr);
  ValidationReport& r = *file_issues;
  const std::string ext = extension_of(path);
  if (!known_format(ext) && !gltf_format(ext)) {
    r.add("unknown-format", Severity::Fatal, 1,
          "unknown mesh format '" + fs::path(path).extension().string() + "' (expected " +
              kReadFormats + ")");
    return {};
  }
  std::string problem;
  const std::optional<std::string> data = read_whole_file(path, problem);
  if (!data) {
    r.add("unreadable", Severity::Fatal, 1, problem);
    return {};
  }
  if (gltf_format(ext)) {  // tinygltf reports what it reads; no census (host/mesh/mesh_gltf.h)
    PolygonSoup soup = read_gltf_soup(path, *data, ext == "glb", &r, colour_out);
    r.vertices = soup.positions.size();
    r.faces = soup.faces.size();
    return soup;
  }

  const Census census = take_census(*data, ext, r);
  r.vertices = census.vertices;
  r.faces = census.faces;
  if (r.has_fatal()) return {};

  PolygonSoup soup;
  FileColour colour;
  std::string openmesh_said;
  bool ok = false;
  {
    std::lock_guard<std::mutex> lock(detail::openmesh_mutex());
    detail::OpenMeshLogCapture capture;
    SoupImporter importer(soup, colour);
    // Geometry, and the vertex colours and texture coordinates host/io/vertex_albedo.h uses.
    OM::IO::Options options;
    options += OM::IO::Options::VertexColor;
    options += OM::IO::Options::VertexTexCoord;
    options += OM::IO::Options::FaceTexCoord;
    ok = OM::IO::IOManager().read(path, importer, options);
    openmesh_said = capture.text();
  }
  if (!ok) {
    r.add("malformed", Severity::Fatal, 1,
          "OpenMesh could not read the file" +
              (openmesh_said.empty() ? std::string() : " (it says: " + openmesh_said + ")"));
    return {};
  }
  if (census.available) {
    const std::size_t expected_faces = census.faces - census.reader_dropped_faces;
    const bool vertices_match =
        !census.vertex_count_known || soup.positions.size() == census.vertices;
    if (!vertices_match || soup.faces.size() != expected_faces) {
      r.add("reader-mismatch", Severity::Fatal, 1,
            "OpenMesh's reader returned " + plural(soup.positions.size(), "vertex", "vertices") +
                " and " + plural(soup.faces.size(), "face", "faces") + " but the file holds " +
                (census.vertex_count_known ? plural(census.vertices, "vertex", "vertices") + " and "
                                           : std::string()) +
                plural(expected_faces, "readable face", "readable faces") +
                " (an unsupported feature, such as comment lines in OFF data?)");
      return {};
    }
    soup.faces.resize(soup.faces.size() + census.reader_dropped_faces);  // counted as degenerate
  }
  r.vertices = soup.positions.size();
  r.faces = soup.faces.size();
  if (colour_out) {
    colour.vertex_colours = census.colours;  // exact values (see SoupImporter)
    colour.coloured = census.coloured;
    colour.colour_type = census.colour_type;
    const std::size_t V = soup.positions.size();
    if (!colour.vertex_uvs.empty()) colour.vertex_uvs.resize(V, SoupImporter::no_uv());
    // OpenMesh's OBJ reader passes every face's corners, without coordinates for a file that
    // has none.
    if (std::all_of(colour.corner_uvs.begin(), colour.corner_uvs.end(),
                    [](const auto& uvs) { return uvs.empty(); }))
      colour.corner_uvs.clear();
    if (!colour.corner_uvs.empty()) colour.corner_uvs.resize(soup.faces.size());
    if (!colour.vertex_uvs.empty() || !colour.corner_uvs.empty()) colour.faces = soup.faces;
    *colour_out = std::move(colour);
  }
  return soup;
}

ValidationReport check_mesh_file(const std::string& path) {
  PolygonSoup soup;
  return inspect(path, soup);
}

bool readable_mesh_path(const std::string& path) {
  const std::string ext = extension_of(path);
  return known_format(ext) || gltf_format(ext);
}

LoadedMesh load_mesh(const std::string& path) {
  PolygonSoup soup;
  LoadedMesh loaded;
  loaded.report = inspect(path, soup, &loaded.colour);
  if (loaded.report.has_fatal()) throw InputError(path, loaded.report.fatal_message());
  loaded.mesh = build_mesh(soup, &loaded.index_map);
  return loaded;
}

std::string encode_mesh(const std::string& path, const Mesh& mesh) {
  const std::string ext = extension_of(path);
  if (!known_format(ext))
    throw InputError(path, "unknown mesh format '" + fs::path(path).extension().string() +
                               "' (expected " + kFormats + ")");
  for (const auto& t : mesh.triangles)
    for (std::uint32_t v : t) PRT_CHECK(v < mesh.positions.size());
  OM::IO::Options options;
  if (ext == "ply" || ext == "stl") options += OM::IO::Options::Binary;
  if (mesh.has_frames() && ext != "stl") options += OM::IO::Options::VertexNormal;
  // 9 significant digits make every float round-trip exactly (FLT_DECIMAL_DIG).
  constexpr std::streamsize kTextPrecision = std::numeric_limits<float>::max_digits10;
  std::ostringstream out(std::ios::binary);
  bool ok = false;
  std::string openmesh_said;
  {
    std::lock_guard<std::mutex> lock(detail::openmesh_mutex());
    detail::OpenMeshLogCapture capture;
    MeshExporter exporter(mesh);
    ok = OM::IO::IOManager().write(out, ext, exporter, options, kTextPrecision);
    openmesh_said = capture.text();
  }
  if (!ok || !out)
    throw InputError(path, "cannot write the mesh" +
                               (openmesh_said.empty() ? std::string()
                                                      : " (OpenMesh says: " + openmesh_said + ")"));
  return std::move(out).str();
}

}  // namespace prt
