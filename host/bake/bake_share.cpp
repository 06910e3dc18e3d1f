#include "host/bake/bake_share.h"

#include <algorithm>

namespace prt {

void LocalShare::start(std::size_t first, std::size_t last, std::size_t batch) {
  last_ = last;
  batch_ = std::max<std::size_t>(1, batch);
  next_.store(first);
}

bool LocalShare::next(std::size_t* begin, std::size_t* end) {
  const std::size_t b = next_.fetch_add(batch_);
  if (b >= last_) return false;
  *begin = b;
  *end = std::min(last_, b + batch_);
  return true;
}

}  // namespace prt
