// How one compression's work is shared between the processes that run it (docs/scale.md,
// Distributed compression). cpca::compress (host/cpca/cpca.h) takes an optional share; without
// one it runs alone. With one, every process holds the whole data and runs the same sequence of
// steps, and each step's expensive part is divided:
//   - an assignment with the full search (every Lloyd pass, and Iterative's passes with
//     Search::Full): each process scores the point chunks of chunk_block (the chunks of
//     Scorer::assign, so each score is the same computation as alone);
//   - an assignment with the candidate search: each process takes the clusters that
//     cluster_owners gives it (the search's tasks are clusters) and scores their members;
//   - the per-cluster fits (mean, PCA, projection; the static fit, each pass's refits, the
//     adaptive fits): each cluster is fitted by its owner, with the single-process code;
//   - LBG's splits: each cluster is split by its owner.
// After each step every process sends what it computed to all (all_gather) and takes the
// others' results into its copy, so every process holds the same model after every step and
// continues identically: LBG's splits, the re-seeding of empty clusters, the stopping rule,
// the undo of a pass, the adaptive allocation and the error sums run everywhere on the same
// numbers, in the single-process order. Nothing is summed across processes, so the model is
// byte for byte the single-process one for every process count.
#pragma once

#include <cstddef>
#include <cstring>
#include <type_traits>
#include <utility>
#include <vector>

#include "host/core/error.h"

namespace prt::cpca {

using Bytes = std::vector<unsigned char>;

class CpcaShare {
 public:
  virtual ~CpcaShare() = default;
  virtual int rank() const = 0;       // this process, in [0, processes())
  virtual int processes() const = 0;  // >= 1
  // Collective (every process calls the same sequence): every process's bytes, in rank order,
  // this one's included. May throw (a failed exchange stops the compression).
  virtual std::vector<Bytes> all_gather(const Bytes& mine) = 0;
};

// The point chunks [first, last) of `chunks` that process `rank` of `ranks` scores: contiguous
// blocks in rank order whose sizes differ by at most one; together they cover every chunk once.
std::pair<std::size_t, std::size_t> chunk_block(std::size_t chunks, int rank, int ranks);

// The owner of each task given its cost (same index): tasks taken in decreasing cost (ties: lower
// index), each to the process with the least cost so far (ties: lower rank). A function of the
// costs alone, so every process computes the same owners.
std::vector<int> cluster_owners(const std::vector<double>& cost, int ranks);

// Appends trivially copyable arrays to bytes, and reads them back in the same order.
class Packer {
 public:
  template <class T>
  void put(const T* data, std::size_t count) {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::size_t at = bytes_.size();
    bytes_.resize(at + count * sizeof(T));
    if (count > 0) std::memcpy(bytes_.data() + at, data, count * sizeof(T));
  }
  template <class T>
  void put(const T& value) {
    put(&value, 1);
  }
  Bytes& bytes() { return bytes_; }

 private:
  Bytes bytes_;
};

class Unpacker {
 public:
  explicit Unpacker(const Bytes& bytes) : bytes_(bytes) {}
  // InternalError when fewer bytes are left than asked for (the processes disagree on a layout).
  template <class T>
  void get(T* data, std::size_t count) {
    static_assert(std::is_trivially_copyable_v<T>);
    PRT_CHECK(count * sizeof(T) <= bytes_.size() - at_);
    if (count > 0) std::memcpy(data, bytes_.data() + at_, count * sizeof(T));
    at_ += count * sizeof(T);
  }
  template <class T>
  T get() {
    T v;
    get(&v, 1);
    return v;
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  const Bytes& bytes_;
  std::size_t at_ = 0;
};

}  // namespace prt::cpca
