// How a bake's work is shared between the processes that run it: where each pass's batches of
// vertices come from, and how a finished pass's transfer reaches the processes that need it.
// The bake (host/bake/bake.h) runs every pass as
//     for each ray level:  start(first, last, batch);  workers: while (next(&b, &e)) bake [b, e)
//     exchange(data, width, to_all)
// One process: LocalShare below (a shared counter over its worker threads; exchange has nothing
// to do). Several (mpirun): host/dist/mpi_bake_share.h hands out the batches across the
// processes and exchanges the vertices each one baked. The result never depends on which
// process or worker baked a batch (every per-vertex quantity depends only on the vertex and the
// seed), so a shared bake is byte for byte the single-process one.
#pragma once

#include <atomic>
#include <cstddef>

namespace prt {

class BakeShare {
 public:
  virtual ~BakeShare() = default;

  // Collective (every process calls the same sequence of start and exchange): from now on the
  // batches of [first, last) are handed out, each of `batch` vertices (the last may be
  // shorter). `batch` is a hint that the implementation may replace with one agreed by all.
  virtual void start(std::size_t first, std::size_t last, std::size_t batch) = 0;
  // Thread-safe: this process's next batch [*begin, *end) of the range, or false when the
  // range has none left for it. May throw (a failed hand-out stops the bake).
  virtual bool next(std::size_t* begin, std::size_t* end) = 0;
  // Collective, after a pass: for every vertex v that some process took since the previous
  // exchange, the `width` floats at data + v * width become that process's, on every process
  // (to_all) or on the root only (the pass whose result nobody reads but the file's writer).
  virtual void exchange(float* data, std::size_t width, bool to_all) = 0;

  // Vertices of the current pass handed out so far over every process, for progress reports
  // (`local`: those this process finished).
  virtual std::size_t progress(std::size_t local) const { return local; }
  // The worker threads over every process, given this process's, for the batch sizes.
  virtual std::size_t workers(std::size_t local) const { return local; }
  // How many processes share the bake.
  virtual int processes() const { return 1; }
};

// One process: batches from an atomic counter shared by its worker threads.
class LocalShare final : public BakeShare {
 public:
  void start(std::size_t first, std::size_t last, std::size_t batch) override;
  bool next(std::size_t* begin, std::size_t* end) override;
  void exchange(float*, std::size_t, bool) override {}

 private:
  std::size_t last_ = 0, batch_ = 1;
  std::atomic<std::size_t> next_{0};
};

}  // namespace prt
