// The transfer kernels' device driver (host/cl/transfer_kernels.h): the work layouts, the
// kernel builds, buffers and launches. The CPU twins are in transfer_twins.cpp and
// transfer_rotation.cpp, the checks they share with the driver in transfer_checks.cpp.
#include "host/cl/transfer_kernels.h"

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/cl/transfer_detail.h"
#include "host/core/error.h"
#include "host/core/sh.h"
#include "kernels/prt_shared.h"

namespace prt {

using namespace transfer_detail;

namespace {

// ---- The device's view of the host structs ----
static_assert(sizeof(PrtRayHit) == sizeof(RayHit), "PrtRayHit must mirror prt::RayHit");
static_assert(offsetof(PrtRayHit, prim) == offsetof(RayHit, prim), "RayHit::prim offset");
static_assert(offsetof(PrtRayHit, u) == offsetof(RayHit, u), "RayHit::u offset");
static_assert(offsetof(PrtRayHit, v) == offsetof(RayHit, v), "RayHit::v offset");
static_assert(sizeof(RayHit::prim) == 4 && sizeof(RayHit::u) == 4 && sizeof(RayHit::v) == 4,
              "RayHit fields must be 32-bit");
static_assert(PRT_NO_HIT == RayHit::kNoHit, "PRT_NO_HIT must be RayHit::kNoHit");
static_assert(PRT_MAX_SH_ORDER <= sh::kMaxOrder, "rotation tables come from prt::sh::Rotation");

// The explicit-vector kernels' tuning: 16 lanes, an accumulator budget of 20 lane vectors per
// work item (10 for doubles), invisible samples skipped for matrices only, gather chunks of 16
// lanes x 4 blocks. Chosen by measurement (docs/bake.md, "Kernel and ray timings"); every
// choice gives the same results.
constexpr int kAccumulatorBudget = 20;
constexpr int kDoubleAccumulatorBudget = kAccumulatorBudget / 2;
constexpr int kGatherLanes = 16;
constexpr int kGatherMaxBlocks = 4;

// Upper bound on one launch's largest buffer: keeps per-launch memory bounded and launches short
// (as host/cl/sh_kernel.cpp).
constexpr std::size_t kMaxLaunchBytes = std::size_t{256} << 20;

// The blocked sums' block size and accumulator precision for a kernel build (kernels/transfer.cl,
// "Blocked sums").
std::string sum_options(Accumulation acc) {
  return " -DPRT_TK_SUM_BLOCK=" + std::to_string(kSumBlock) +
         " -DPRT_TK_DOUBLE=" + (acc == Accumulation::Double ? "1" : "0");
}

// How project_visibility splits one vertex's output over work items (kernels/transfer.cl).
struct ProjectLayout {
  Accumulation acc = Accumulation::Float;
  bool has_z = false;
  bool skip = false;  // branch over invisible samples
  int lanes = 16;
  int rows = 1;  // N_r, or 1 for vectors
  int rb = 1;    // rows per work item
  int nrb = 1;   // row blocks
  int cc = 1;    // lane blocks per work item
  int ncc = 1;   // column chunks
  int rows_pad() const { return rb * nrb; }
  int cols_pad() const { return ncc * cc * lanes; }
  int items_per_vertex() const { return nrb * ncc; }
  std::string options() const {
    return "-DPRT_TK_PROJECT -DPRT_TK_LANES=" + std::to_string(lanes) +
           " -DPRT_TK_HAS_Z=" + std::to_string(has_z ? 1 : 0) +
           " -DPRT_TK_SKIP=" + std::to_string(skip ? 1 : 0) + " -DPRT_TK_RB=" + std::to_string(rb) +
           " -DPRT_TK_NRB=" + std::to_string(nrb) + " -DPRT_TK_CC=" + std::to_string(cc) +
           " -DPRT_TK_NCC=" + std::to_string(ncc) + sum_options(acc);
  }
};

ProjectLayout make_layout(int rows, int cols, Accumulation acc) {
  ProjectLayout p;
  p.acc = acc;
  const int budget = acc == Accumulation::Double ? kDoubleAccumulatorBudget : kAccumulatorBudget;
  p.has_z = rows > 0;
  p.skip = p.has_z;
  p.lanes = cols <= 4 ? 4 : cols <= 8 ? 8 : 16;
  p.rows = std::max(rows, 1);
  const int blocks = ceil_div(cols, p.lanes);
  p.ncc = ceil_div(blocks, budget);
  p.cc = ceil_div(blocks, p.ncc);  // balanced chunks
  const int rb_max = std::max(1, budget / p.cc);
  p.nrb = ceil_div(p.rows, std::min(rb_max, p.rows));
  p.rb = ceil_div(p.rows, p.nrb);  // balanced row blocks
  return p;
}

// gather_hits: lane blocks per work item for a row width, and the padded row stride.
int gather_blocks(int width) { return std::min(kGatherMaxBlocks, ceil_div(width, kGatherLanes)); }
int gather_stride(int width) {
  return static_cast<int>(round_up(static_cast<std::size_t>(width),
                                   static_cast<std::size_t>(gather_blocks(width) * kGatherLanes)));
}

// Rows of `row` floats read in place with up to `overrun` floats past a row's end: the first row
// whose reads could pass the end of `count` rows, and the padded copy of the rows from there on
// (the kernels read those from the copy). count = 0 gives an empty copy.
std::size_t tail_first(std::size_t count, std::size_t row, std::size_t overrun) {
  const std::size_t k = 1 + overrun / std::max<std::size_t>(row, 1);
  return count > k ? count - k : 0;
}

std::vector<float> tail_copy(const float* data, std::size_t count, std::size_t row,
                             std::size_t overrun) {
  const std::size_t first = tail_first(count, row, overrun);
  std::vector<float> tail((count - first) * row + overrun, 0.0f);
  if (count > first) std::copy_n(data + first * row, (count - first) * row, tail.begin());
  return tail;
}

// ---- glossy_gather: shape, checks ----

// Output rows per work item of glossy_gather (lane vectors of running sums, one per row, next to
// the gathered row r and the source loads). 25 keeps a whole 25 x 25 matrix's column chunk in
// one work item, so r (3 N_e lane-vector products per hit) is computed once per chunk (the
// timings: docs/bake.md, "Kernel and ray timings").
constexpr int kGlossyRowBudget = 25;

// How glossy_gather splits one vertex's output over work items (kernels/transfer.cl).
struct GlossyLayout {
  Accumulation acc = Accumulation::Float;
  int lanes = 16;
  int rows = 1;  // N_r
  int rb = 1;    // rows per work item
  int nrb = 1;   // row blocks
  int ncc = 1;   // column chunks (one lane block each)
  int cols = 1;  // N_l
  int source_rows = 1;
  int channels = 1;
  int view_order = 1;
  bool view_op = false;
  int rows_pad() const { return rb * nrb; }
  int cols_pad() const { return ncc * lanes; }
  int gp() const { return ceil_div(source_rows, lanes) * lanes; }
  std::size_t vstride() const {
    return static_cast<std::size_t>(channels) * static_cast<std::size_t>(source_rows) *
           static_cast<std::size_t>(cols);
  }
  int items_per_vertex() const { return channels * nrb * ncc; }
  std::string options() const {
    return "-DPRT_TK_GLOSSY -DPRT_TK_LANES=" + std::to_string(lanes) +
           " -DPRT_TK_RB=" + std::to_string(rb) + " -DPRT_TK_NRB=" + std::to_string(nrb) +
           " -DPRT_TK_NCC=" + std::to_string(ncc) + " -DPRT_TK_COLS=" + std::to_string(cols) +
           " -DPRT_TK_SRC_ROWS=" + std::to_string(source_rows) +
           " -DPRT_TK_CHANNELS=" + std::to_string(channels) +
           " -DPRT_TK_VIEW_ORDER=" + std::to_string(view_order) +
           " -DPRT_TK_VIEW_OP=" + std::to_string(view_op ? 1 : 0) + sum_options(acc);
  }
};

GlossyLayout make_glossy_layout(const GlossySource& s, const ProjectionTables& t,
                                Accumulation acc) {
  GlossyLayout g;
  g.acc = acc;
  g.lanes = t.cols <= 4 ? 4 : t.cols <= 8 ? 8 : 16;
  g.rows = t.rows;
  g.ncc = ceil_div(t.cols, g.lanes);
  g.nrb = ceil_div(t.rows, std::min(kGlossyRowBudget, t.rows));
  g.rb = ceil_div(t.rows, g.nrb);
  g.cols = t.cols;
  g.source_rows = s.source_rows;
  g.channels = s.channels;
  g.view_order = s.view_order;
  g.view_op = s.view_operator != nullptr;
  return g;
}

}  // namespace

// ---- Accumulation ----

const char* to_string(Accumulation a) { return a == Accumulation::Double ? "double" : "float"; }

Accumulation parse_accumulation(const std::string& name) {
  if (name == "float") return Accumulation::Float;
  if (name == "double") return Accumulation::Double;
  throw InputError::value("accumulate",
                          "unknown accumulation '" + name + "' (expected float|double)");
}

bool supports_double(cl::Device& device) {
  if (device.info().fp64) return true;
  const std::string extensions =
      cl::checked("reading CL_DEVICE_EXTENSIONS of '" + device.info().name + "'",
                  [&] { return device.device().getInfo<CL_DEVICE_EXTENSIONS>(); });
  // A space-separated list of names, matched whole.
  std::size_t at = 0;
  while (at < extensions.size()) {
    const std::size_t end = std::min(extensions.find(' ', at), extensions.size());
    if (extensions.compare(at, end - at, "cl_khr_fp64") == 0) return true;
    at = end + 1;
  }
  return false;
}

// ---- The device ----

namespace {

// A device buffer that is replaced by a larger one when a batch needs more bytes.
struct GrowingBuffer {
  ::cl::Buffer buffer;
  std::size_t bytes = 0;
};

// Work-group size of every launch. The kernels do not use local memory or barriers; the size
// only sets how many work items PoCL runs per task (its CPU drivers schedule whole groups on
// worker threads), so it is small enough to balance small batches over the cores.
constexpr std::size_t kWorkGroup = 16;

}  // namespace

struct TransferKernels::Impl {
  cl::Device& device;
  Accumulation acc = Accumulation::Float;
  int samples = 0;
  int cols = 0;
  int rows = 0;
  ProjectLayout layout;
  std::size_t max_bytes = 0;
  std::size_t max_vertices_per_launch = 0;

  ::cl::Kernel project;
  ::cl::Kernel rotate;           // built on first use
  ::cl::Kernel gather;           // built by set_gather_source for its width
  int gather_kernel_blocks = 0;  // PRT_TK_GC of `gather`, 0 before the first
  ::cl::Buffer y, z;
  bool x_uploaded = false;
  ::cl::Buffer x_index, x_value;

  GrowingBuffer visible, project_out, rotations, rotate_data, gather_out;
  ::cl::Buffer gather_triangles, gather_prev, gather_prev_tail;
  std::size_t gather_tail_first = 0;
  std::vector<float> staging;  // padded project_visibility output on its way to the caller
  bool gather_source = false;
  std::size_t triangle_count = 0;
  int width = 0;
  int stride = 0;

  // glossy_gather: the z table as given (padded per layout on set_glossy_source), the kernel of
  // the current shape and the per-source buffers.
  std::vector<float> z_host;
  ::cl::Kernel glossy;
  std::string glossy_options;
  GlossyLayout glossy_layout;
  bool glossy_source = false;
  std::size_t glossy_vertex_count = 0;
  std::size_t glossy_triangle_count = 0;
  ::cl::Buffer g_frames, g_triangles, g_dirs, g_sh, g_view, g_z, g_src, g_src_tail;
  std::size_t glossy_tail_first = 0;
  GrowingBuffer g_out;
  std::vector<float> g_staging;

  explicit Impl(cl::Device& d) : device(d) {}

  std::string on_device() const { return " on '" + device.info().name + "'"; }

  // At least 16 bytes: OpenCL has no empty buffers, and the degenerate cases (S = 0, no
  // triangles) still bind an argument.
  ::cl::Buffer make_buffer(cl_mem_flags flags, std::size_t bytes, const std::string& what) {
    return cl::checked(what + " buffer, " + std::to_string(bytes) + " bytes" + on_device(), [&] {
      return ::cl::Buffer(device.context(), flags, std::max<std::size_t>(bytes, 16));
    });
  }

  // A read-only buffer over the caller's array (CL_MEM_USE_HOST_PTR): devices that share host
  // memory (PoCL's CPU devices) read it in place, others copy it on use. The array must stay
  // unchanged while the buffer is in use. At least 16 bytes, as make_buffer.
  ::cl::Buffer wrap(const void* data, std::size_t bytes, const std::string& what) {
    if (bytes == 0 || data == nullptr) return make_buffer(CL_MEM_READ_ONLY, 16, what);
    return cl::checked(
        what + " buffer over the host array, " + std::to_string(bytes) + " bytes" + on_device(),
        [&] {
          return ::cl::Buffer(device.context(), CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR, bytes,
                              const_cast<void*>(data));
        });
  }

  void ensure(GrowingBuffer& b, cl_mem_flags flags, std::size_t bytes, const std::string& what) {
    if (b.bytes >= bytes && b.bytes > 0) return;
    b.buffer = ::cl::Buffer();  // release the old one first: peak memory is the new size
    b.buffer = make_buffer(flags, bytes, what);
    b.bytes = std::max<std::size_t>(bytes, 16);
  }

  // Vertices per launch: every buffer of a launch stays below max_bytes, the global size below
  // 2^31 (kernels index work items with int).
  std::size_t launch_vertices(std::size_t total, std::size_t bytes_per_vertex,
                              std::size_t items_per_vertex) const {
    std::size_t n =
        std::max<std::size_t>(1, max_bytes / std::max<std::size_t>(bytes_per_vertex, 1));
    n = std::min(n, (std::size_t{1} << 30) / items_per_vertex);
    if (max_vertices_per_launch > 0) n = std::min(n, max_vertices_per_launch);
    return std::min(n, total);
  }

  // Builds one kernel of transfer.cl (the program is cached by the Device per options).
  ::cl::Kernel build(const char* name, const std::string& options) {
    // Correctly rounded division and sqrt make rotate_sh round like its twin (the other kernels
    // neither divide nor take roots); devices without them differ by a few ulp there.
    const std::string all = (device.info().fp32_correctly_rounded_divide_sqrt
                                 ? "-cl-fp32-correctly-rounded-divide-sqrt "
                                 : "") +
                            options;
    ::cl::Program program = device.build("transfer.cl", all);
    return cl::checked(std::string("creating kernel ") + name + " (" + all + ")" + on_device(),
                       [&] { return ::cl::Kernel(program, name); });
  }

  void run(::cl::Kernel& kernel, std::size_t items) {
    device.queue().enqueueNDRangeKernel(kernel, ::cl::NullRange,
                                        ::cl::NDRange(round_up(items, kWorkGroup)),
                                        ::cl::NDRange(kWorkGroup));
  }
};

TransferKernels::TransferKernels(cl::Device& device, const ProjectionTables& tables,
                                 Accumulation acc)
    : impl_(std::make_unique<Impl>(device)) {
  check_tables(tables);
  if (acc == Accumulation::Double && !supports_double(device))
    throw InputError::value("accumulate", "device " + device.info().name +
                                              " has no double precision (cl_khr_fp64); use "
                                              "accumulate float");
  Impl& m = *impl_;
  m.acc = acc;
  m.samples = tables.samples;
  m.cols = tables.cols;
  m.rows = tables.rows;
  m.layout = make_layout(tables.rows, tables.cols, acc);
  m.z_host = tables.z;
  m.max_bytes = std::min<std::uint64_t>(device.info().max_alloc, kMaxLaunchBytes);
  const ProjectLayout& p = m.layout;

  m.project = m.build("project_visibility", p.options());

  const std::vector<float> y = padded(tables.y, m.samples, m.cols, p.cols_pad());
  m.y = m.make_buffer(CL_MEM_READ_ONLY, y.size() * sizeof(float), "y table");
  std::vector<float> z;
  if (p.has_z) z = padded(tables.z, m.samples, m.rows, p.rows_pad());
  m.z = m.make_buffer(CL_MEM_READ_ONLY, z.size() * sizeof(float), "z table");
  cl::checked("uploading the projection tables" + m.on_device(), [&] {
    if (!y.empty())
      device.queue().enqueueWriteBuffer(m.y, CL_TRUE, 0, y.size() * sizeof(float), y.data());
    if (!z.empty())
      device.queue().enqueueWriteBuffer(m.z, CL_TRUE, 0, z.size() * sizeof(float), z.data());
  });
}

TransferKernels::~TransferKernels() = default;

void TransferKernels::set_max_vertices_per_launch(std::size_t vertices) {
  impl_->max_vertices_per_launch = vertices;
}

void TransferKernels::project_visibility(const std::uint8_t* visible, std::size_t vertices,
                                         float* out) {
  Impl& m = *impl_;
  if (vertices == 0) return;
  const ProjectLayout& p = m.layout;
  const std::size_t s = static_cast<std::size_t>(m.samples);
  const std::size_t out_row_bytes = static_cast<std::size_t>(p.cols_pad()) * sizeof(float);
  const std::size_t out_vertex_bytes = out_row_bytes * static_cast<std::size_t>(p.rows_pad());
  const std::size_t rows = static_cast<std::size_t>(p.rows);
  const bool padded_out = p.cols_pad() != m.cols || p.rows_pad() != p.rows;
  const std::size_t host_vertex_floats = rows * static_cast<std::size_t>(m.cols);
  const std::size_t chunk = m.launch_vertices(vertices, std::max(s, out_vertex_bytes),
                                              static_cast<std::size_t>(p.items_per_vertex()));
  m.ensure(m.visible, CL_MEM_READ_ONLY, chunk * s, "project_visibility visibility");
  m.ensure(m.project_out, CL_MEM_WRITE_ONLY, chunk * out_vertex_bytes, "project_visibility output");
  ::cl::CommandQueue& queue = m.device.queue();
  for (std::size_t first = 0; first < vertices; first += chunk) {
    const std::size_t n = std::min(chunk, vertices - first);
    cl::checked(
        "project_visibility launch of " + std::to_string(n) + " vertices x " + std::to_string(s) +
            " samples" + m.on_device(),
        [&] {
          if (s > 0)
            queue.enqueueWriteBuffer(m.visible.buffer, CL_FALSE, 0, n * s, visible + first * s);
          m.project.setArg(0, m.visible.buffer);
          m.project.setArg(1, static_cast<cl_int>(n));
          m.project.setArg(2, static_cast<cl_int>(m.samples));
          m.project.setArg(3, m.y);
          m.project.setArg(4, m.z);
          m.project.setArg(5, m.project_out.buffer);
          m.run(m.project, n * static_cast<std::size_t>(p.items_per_vertex()));
          // Blocking: also completes the write and the kernel (in-order queue), so
          // `visible` may be reused by the caller on return.
          float* dst = out + first * host_vertex_floats;
          if (!padded_out) {
            queue.enqueueReadBuffer(m.project_out.buffer, CL_TRUE, 0, n * out_vertex_bytes, dst);
            return;
          }
          // Padding (columns past N_l, rows past N_r) is dropped on the host: one
          // contiguous read and a copy, not a rectangular read (a copy per row; docs/bake.md,
          // "Kernel and ray timings").
          m.staging.resize(n * out_vertex_bytes / sizeof(float));
          queue.enqueueReadBuffer(m.project_out.buffer, CL_TRUE, 0, n * out_vertex_bytes,
                                  m.staging.data());
          const std::size_t cp = static_cast<std::size_t>(p.cols_pad());
          const std::size_t rp = static_cast<std::size_t>(p.rows_pad());
          for (std::size_t v = 0; v < n; ++v)
            for (std::size_t r = 0; r < rows; ++r)
              std::copy_n(m.staging.data() + (v * rp + r) * cp, m.cols,
                          dst + (v * rows + r) * static_cast<std::size_t>(m.cols));
        });
  }
}

void TransferKernels::rotate_sh(int order, const float* rotations, std::size_t vertices, int count,
                                float* data) {
  Impl& m = *impl_;
  check_rotate_args(order, count);
  check_rotations(rotations, vertices);
  if (vertices == 0 || count == 0) return;
  ::cl::CommandQueue& queue = m.device.queue();
  if (!m.x_uploaded) {
    m.rotate = m.build("rotate_sh", "-DPRT_TK_ROTATE");
    const XTables& x = x_tables();
    const std::size_t index_bytes = x.index.size() * sizeof(cl_int);
    const std::size_t value_bytes = x.value.size() * sizeof(float);
    m.x_index = m.make_buffer(CL_MEM_READ_ONLY, index_bytes, "rotate_sh band matrix indices");
    m.x_value = m.make_buffer(CL_MEM_READ_ONLY, value_bytes, "rotate_sh band matrix values");
    cl::checked("uploading the rotate_sh band matrices" + m.on_device(), [&] {
      queue.enqueueWriteBuffer(m.x_index, CL_TRUE, 0, index_bytes, x.index.data());
      queue.enqueueWriteBuffer(m.x_value, CL_TRUE, 0, value_bytes, x.value.data());
    });
    m.x_uploaded = true;
  }
  const std::size_t vector_bytes =
      static_cast<std::size_t>(PRT_SH_NUM_COEFFS(order)) * sizeof(float);
  const std::size_t vertex_bytes = vector_bytes * static_cast<std::size_t>(count);
  const std::size_t chunk = m.launch_vertices(vertices, vertex_bytes, 1);
  m.ensure(m.rotations, CL_MEM_READ_ONLY, chunk * 9 * sizeof(float), "rotate_sh rotations");
  m.ensure(m.rotate_data, CL_MEM_READ_WRITE, chunk * vertex_bytes, "rotate_sh data");
  for (std::size_t first = 0; first < vertices; first += chunk) {
    const std::size_t n = std::min(chunk, vertices - first);
    cl::checked(
        "rotate_sh launch of " + std::to_string(n) + " vertices x " + std::to_string(count) +
            " vectors at order " + std::to_string(order) + m.on_device(),
        [&] {
          queue.enqueueWriteBuffer(m.rotations.buffer, CL_FALSE, 0, n * 9 * sizeof(float),
                                   rotations + first * 9);
          queue.enqueueWriteBuffer(m.rotate_data.buffer, CL_FALSE, 0, n * vertex_bytes,
                                   reinterpret_cast<const char*>(data) + first * vertex_bytes);
          m.rotate.setArg(0, m.rotations.buffer);
          m.rotate.setArg(1, static_cast<cl_int>(n));
          m.rotate.setArg(2, static_cast<cl_int>(count));
          m.rotate.setArg(3, static_cast<cl_int>(order));
          m.rotate.setArg(4, m.x_index);
          m.rotate.setArg(5, m.x_value);
          m.rotate.setArg(6, m.rotate_data.buffer);
          m.run(m.rotate, n);
          queue.enqueueReadBuffer(m.rotate_data.buffer, CL_TRUE, 0, n * vertex_bytes,
                                  reinterpret_cast<char*>(data) + first * vertex_bytes);
        });
  }
}

void TransferKernels::set_gather_source(const std::uint32_t* triangles, std::size_t triangle_count,
                                        const float* prev, std::size_t vertex_count, int width) {
  Impl& m = *impl_;
  check_gather_args(0, width);
  check_triangles(triangles, triangle_count, vertex_count);
  m.gather_source = false;  // stays unset if an upload fails
  const int blocks = gather_blocks(width);
  if (blocks != m.gather_kernel_blocks) {
    m.gather =
        m.build("gather_hits", "-DPRT_TK_GATHER -DPRT_TK_LANES=" + std::to_string(kGatherLanes) +
                                   " -DPRT_TK_GC=" + std::to_string(blocks) + sum_options(m.acc));
    m.gather_kernel_blocks = blocks;
  }
  const int stride = gather_stride(width);
  const std::size_t w = static_cast<std::size_t>(width);
  const std::size_t overrun = static_cast<std::size_t>(stride - width);
  // Borrowed in place (no copy per worker on CPU devices); the rows whose reads could pass the
  // end of prev are copied, padded (transfer.cl gather_hits).
  m.gather_triangles =
      m.wrap(triangles, 3 * triangle_count * sizeof(std::uint32_t), "gather_hits triangles");
  m.gather_prev = m.wrap(prev, vertex_count * w * sizeof(float), "gather_hits previous bounce");
  const std::vector<float> tail = vertex_count > 0 ? tail_copy(prev, vertex_count, w, overrun)
                                                   : std::vector<float>(overrun, 0.0f);
  m.gather_prev_tail =
      m.make_buffer(CL_MEM_READ_ONLY, tail.size() * sizeof(float), "gather_hits previous tail");
  cl::checked("uploading the gather source's tail (" + std::to_string(vertex_count) + " x " +
                  std::to_string(width) + " floats)" + m.on_device(),
              [&] {
                if (!tail.empty())
                  m.device.queue().enqueueWriteBuffer(m.gather_prev_tail, CL_TRUE, 0,
                                                      tail.size() * sizeof(float), tail.data());
              });
  m.gather_tail_first = tail_first(vertex_count, w, overrun);
  m.triangle_count = triangle_count;
  m.width = width;
  m.stride = stride;
  m.gather_source = true;
}

void TransferKernels::gather_hits(const RayHit* hits, std::size_t vertices, int samples,
                                  float scale, float* out) {
  Impl& m = *impl_;
  if (!m.gather_source)
    throw std::logic_error("TransferKernels::gather_hits: set_gather_source was not called");
  check_gather_args(samples, m.width);
  check_hits(hits, vertices, samples, m.triangle_count);
  if (vertices == 0) return;
  const std::size_t s = static_cast<std::size_t>(samples);
  const std::size_t row_bytes = static_cast<std::size_t>(m.stride) * sizeof(float);
  const std::size_t host_row_bytes = static_cast<std::size_t>(m.width) * sizeof(float);
  const std::size_t chunks =
      static_cast<std::size_t>(m.stride / (m.gather_kernel_blocks * kGatherLanes));
  const std::size_t chunk =
      m.launch_vertices(vertices, std::max(s * sizeof(RayHit), row_bytes), chunks);
  m.ensure(m.gather_out, CL_MEM_WRITE_ONLY, chunk * row_bytes, "gather_hits output");
  ::cl::CommandQueue& queue = m.device.queue();
  for (std::size_t first = 0; first < vertices; first += chunk) {
    const std::size_t n = std::min(chunk, vertices - first);
    cl::checked("gather_hits launch of " + std::to_string(n) + " vertices x " + std::to_string(s) +
                    " samples, width " + std::to_string(m.width) + m.on_device(),
                [&] {
                  // The hits in place (no copy per worker on CPU devices).
                  const ::cl::Buffer hit_buffer =
                      m.wrap(s > 0 ? hits + first * s : nullptr, n * s * sizeof(RayHit),
                             "gather_hits hits");
                  m.gather.setArg(0, hit_buffer);
                  m.gather.setArg(1, static_cast<cl_int>(n));
                  m.gather.setArg(2, static_cast<cl_int>(samples));
                  m.gather.setArg(3, m.gather_triangles);
                  m.gather.setArg(4, m.gather_prev);
                  m.gather.setArg(5, m.gather_prev_tail);
                  m.gather.setArg(6, static_cast<cl_int>(m.gather_tail_first));
                  m.gather.setArg(7, static_cast<cl_int>(m.width));
                  m.gather.setArg(8, static_cast<cl_int>(m.stride));
                  m.gather.setArg(9, scale);
                  m.gather.setArg(10, m.gather_out.buffer);
                  m.run(m.gather, n * chunks);
                  queue.enqueueReadBufferRect(m.gather_out.buffer, CL_TRUE, {0, 0, 0}, {0, 0, 0},
                                              {host_row_bytes, n, 1}, row_bytes, 0, host_row_bytes,
                                              0, out + first * static_cast<std::size_t>(m.width));
                });
  }
}

void TransferKernels::release_buffers() {
  Impl& m = *impl_;
  for (GrowingBuffer* b :
       {&m.visible, &m.project_out, &m.rotations, &m.rotate_data, &m.gather_out, &m.g_out})
    *b = GrowingBuffer();
  std::vector<float>().swap(m.staging);
  std::vector<float>().swap(m.g_staging);
}

void TransferKernels::clear_glossy_source() {
  Impl& m = *impl_;
  m.glossy_source = false;
  m.g_frames = m.g_triangles = m.g_dirs = m.g_sh = m.g_view = m.g_z = m.g_src = m.g_src_tail =
      ::cl::Buffer();
}

void TransferKernels::set_glossy_source(const GlossySource& s) {
  Impl& m = *impl_;
  ProjectionTables shape;  // the constructor's tables, as far as the checks need them
  shape.samples = m.samples;
  shape.cols = m.cols;
  shape.rows = m.rows;
  shape.z = m.z_host;
  clear_glossy_source();  // a failed set leaves none: the previous pointers may be stale
  check_glossy_source(s, shape);
  const GlossyLayout g = make_glossy_layout(s, shape, m.acc);
  if (g.options() != m.glossy_options) {
    m.glossy = m.build("glossy_gather", g.options());
    m.glossy_options = g.options();
  }
  m.glossy_layout = g;
  const std::size_t S = static_cast<std::size_t>(m.samples);
  const std::size_t V = s.vertex_count;
  const std::size_t ny = static_cast<std::size_t>(s.view_order) * s.view_order;
  const std::size_t vstride = g.vstride();
  const std::vector<float> sh_ab = glossy_sh_factors(s.view_order);
  const std::vector<float> z = padded(m.z_host, m.samples, m.rows, g.rows_pad());
  std::vector<float> view;
  if (s.view_operator) {
    view.assign(ny * static_cast<std::size_t>(g.gp()), 0.0f);
    for (std::size_t a = 0; a < ny; ++a)
      std::copy_n(s.view_operator + a * static_cast<std::size_t>(s.source_rows), s.source_rows,
                  view.begin() + static_cast<std::ptrdiff_t>(a * static_cast<std::size_t>(g.gp())));
  }
  // The vertices whose reads could pass the end of the source, padded (transfer.cl).
  const std::size_t overrun = static_cast<std::size_t>(g.cols_pad() - g.cols);
  const std::vector<float> tail = tail_copy(s.source, V, vstride, overrun);
  const std::string what = " (glossy source: " + std::to_string(V) + " vertices, " +
                           std::to_string(s.triangle_count) + " triangles)" + m.on_device();
  auto upload = [&](const void* data, std::size_t bytes, const char* name) {
    ::cl::Buffer b = m.make_buffer(CL_MEM_READ_ONLY, bytes, std::string("glossy_gather ") + name);
    if (bytes > 0)
      cl::checked(std::string("uploading glossy_gather ") + name + what,
                  [&] { m.device.queue().enqueueWriteBuffer(b, CL_FALSE, 0, bytes, data); });
    return b;
  };
  // The borrowed arrays in place (no copy per worker on CPU devices), the tables uploaded.
  m.g_frames = m.wrap(s.frames, 9 * V * sizeof(float), "glossy_gather frames");
  m.g_triangles =
      m.wrap(s.triangles, 3 * s.triangle_count * sizeof(std::uint32_t), "glossy_gather triangles");
  m.g_dirs = m.wrap(s.directions, 3 * S * sizeof(float), "glossy_gather directions");
  m.g_sh = upload(sh_ab.data(), sh_ab.size() * sizeof(float), "SH factors");
  m.g_view = upload(view.data(), view.size() * sizeof(float), "view operator");
  m.g_z = upload(z.data(), z.size() * sizeof(float), "z table");
  m.g_src_tail = upload(tail.data(), tail.size() * sizeof(float), "source tail");
  m.glossy_tail_first = tail_first(V, vstride, overrun);
  // The source in place (see the header): the vertices before tail_first are read from it.
  m.g_src = m.wrap(s.source, V * vstride * sizeof(float), "glossy_gather source");
  cl::checked("finishing the glossy source uploads" + what, [&] { m.device.queue().finish(); });
  m.glossy_vertex_count = V;
  m.glossy_triangle_count = s.triangle_count;
  m.glossy_source = true;
}

void TransferKernels::glossy_gather(const RayHit* hits, std::size_t first, std::size_t vertices,
                                    float* out) {
  Impl& m = *impl_;
  if (!m.glossy_source)
    throw std::logic_error("TransferKernels::glossy_gather: set_glossy_source was not called");
  GlossySource bounds;
  bounds.vertex_count = m.glossy_vertex_count;
  check_glossy_batch(bounds, first, vertices);
  check_hits(hits, vertices, m.samples, m.glossy_triangle_count);
  if (vertices == 0) return;
  const GlossyLayout& g = m.glossy_layout;
  const std::size_t S = static_cast<std::size_t>(m.samples);
  const std::size_t C = static_cast<std::size_t>(g.channels);
  const std::size_t R = static_cast<std::size_t>(g.rows);
  const std::size_t N = static_cast<std::size_t>(g.cols);
  const std::size_t rp = static_cast<std::size_t>(g.rows_pad());
  const std::size_t cp = static_cast<std::size_t>(g.cols_pad());
  const std::size_t out_vertex_bytes = C * rp * cp * sizeof(float);
  const bool padded_out = rp != R || cp != N;
  const std::size_t chunk =
      m.launch_vertices(vertices, std::max(S * sizeof(RayHit), out_vertex_bytes),
                        static_cast<std::size_t>(g.items_per_vertex()));
  m.ensure(m.g_out, CL_MEM_WRITE_ONLY, chunk * out_vertex_bytes, "glossy_gather output");
  ::cl::CommandQueue& queue = m.device.queue();
  for (std::size_t begin = 0; begin < vertices; begin += chunk) {
    const std::size_t n = std::min(chunk, vertices - begin);
    cl::checked("glossy_gather launch of " + std::to_string(n) + " vertices x " +
                    std::to_string(S) + " samples" + m.on_device(),
                [&] {
                  const ::cl::Buffer hit_buffer =
                      m.wrap(S > 0 ? hits + begin * S : nullptr, n * S * sizeof(RayHit),
                             "glossy_gather hits");
                  ::cl::Kernel& k = m.glossy;
                  k.setArg(0, hit_buffer);
                  k.setArg(1, static_cast<cl_int>(n));
                  k.setArg(2, static_cast<cl_int>(S));
                  k.setArg(3, static_cast<cl_int>(first + begin));
                  k.setArg(4, m.g_frames);
                  k.setArg(5, m.g_triangles);
                  k.setArg(6, m.g_dirs);
                  k.setArg(7, m.g_sh);
                  k.setArg(8, m.g_view);
                  k.setArg(9, m.g_z);
                  k.setArg(10, m.g_src);
                  k.setArg(11, m.g_src_tail);
                  k.setArg(12, static_cast<cl_int>(m.glossy_tail_first));
                  k.setArg(13, m.g_out.buffer);
                  m.run(k, n * static_cast<std::size_t>(g.items_per_vertex()));
                  float* dst = out + begin * C * R * N;
                  if (!padded_out) {
                    queue.enqueueReadBuffer(m.g_out.buffer, CL_TRUE, 0, n * out_vertex_bytes, dst);
                    return;
                  }
                  m.g_staging.resize(n * out_vertex_bytes / sizeof(float));
                  queue.enqueueReadBuffer(m.g_out.buffer, CL_TRUE, 0, n * out_vertex_bytes,
                                          m.g_staging.data());
                  for (std::size_t v = 0; v < n * C; ++v)
                    for (std::size_t r = 0; r < R; ++r)
                      std::copy_n(m.g_staging.data() + (v * rp + r) * cp, N, dst + (v * R + r) * N);
                });
  }
}

}  // namespace prt
