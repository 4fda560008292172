// Vectors on 64-byte boundaries: eight doubles (one particle's row, or one
// line of eight lanes) then fill exactly one cache line, and a 512-bit load
// of them never splits across two.
#pragma once
#include <cstddef>
#include <new>
#include <vector>

namespace slipfork {

template <class T>
struct CacheLineAllocator {
  using value_type = T;
  CacheLineAllocator() = default;
  template <class U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
  void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t(64)); }
  template <class U>
  bool operator==(const CacheLineAllocator<U>&) const { return true; }
};

template <class T>
using CacheLineVector = std::vector<T, CacheLineAllocator<T>>;

}  // namespace slipfork
