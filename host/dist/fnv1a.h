// 64-bit FNV-1a (Fowler, Noll, Vo; offset basis 0xcbf29ce484222325, prime 0x100000001b3) over
// named fields: the fingerprints that a shared job's ranks compare (host/dist/*_fingerprint.h).
// Each field is hashed as its name, its size and its bytes, so that neighbouring fields cannot
// trade bytes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

namespace prt::dist {

class Fnv1a {
 public:
  void bytes(const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) {
      h_ ^= p[i];
      h_ *= kPrime;
    }
  }
  // A field: its name, its size and its bytes, so that neighbouring fields cannot trade bytes.
  void field(std::string_view name, const void* data, std::size_t size) {
    bytes(name.data(), name.size());
    const std::uint64_t n = size;
    bytes(&n, sizeof n);
    bytes(data, size);
  }
  template <class T>
  void value(std::string_view name, const T& v) {
    field(name, &v, sizeof v);
  }
  void text(std::string_view name, std::string_view s) { field(name, s.data(), s.size()); }
  template <class T>
  void array(std::string_view name, const std::vector<T>& v) {
    field(name, v.data(), v.size() * sizeof(T));
  }
  std::uint64_t get() const { return h_; }

 private:
  static constexpr std::uint64_t kPrime = 0x100000001b3ULL;
  std::uint64_t h_ = 0xcbf29ce484222325ULL;
};

}  // namespace prt::dist
