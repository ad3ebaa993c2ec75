// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn: tensor aliases, the memory layout every nn/ kernel uses, aligned buffers and the workspace.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <unsupported/Eigen/CXX11/Tensor>

#include "flowslam/core/error.hpp"
#include "flowslam/nn/thread_pool.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// @file
/// **Memory layout.** Every nn/ tensor is *row-major* (C order), exactly as PyTorch stores a contiguous tensor and
/// as safetensors files hold it, so weights load with a plain copy and no transpose:
/// - a feature map is `Tensor3<S>` with dimensions (C, H, W): element (c, y, x) sits at `(c·H + y)·W + x`
///   (PyTorch NCHW with N = 1; a batch is a loop over images);
/// - a convolution weight is `Tensor4<S>` with dimensions (O, I/groups, kH, kW), PyTorch's Conv2d layout;
/// - a bias is `Tensor1<S>` (O).
/// Eigen's Tensor default is column-major; the `Eigen::RowMajor` option is therefore part of every alias, and a
/// (C, H, W) map viewed as a matrix is C × (H·W) row-major (`as_matrix`).
///
/// **Allocation.** Kernels write into caller-owned output tensors, which are resized only when their shape changes
/// (Eigen reallocates a Tensor only when its total size changes), and take their scratch memory from a
/// `Workspace`, which grows on first use and then keeps its buffers. A network that is run repeatedly on inputs of
/// the same size therefore performs no heap allocation after its first call (tested in tests/nn/test_no_alloc.cpp).

/// Tensor index type (Eigen's, signed).
using Index = Eigen::Index;

template <class S>
using Tensor1 = Eigen::Tensor<S, 1, Eigen::RowMajor, Index>;
template <class S>
using Tensor2 = Eigen::Tensor<S, 2, Eigen::RowMajor, Index>;
/// A feature map (C, H, W), row-major.
template <class S>
using Tensor3 = Eigen::Tensor<S, 3, Eigen::RowMajor, Index>;
/// A convolution weight (O, I/groups, kH, kW), row-major.
template <class S>
using Tensor4 = Eigen::Tensor<S, 4, Eigen::RowMajor, Index>;

/// Mutable and read-only views of a (C, H, W) map; a `const Tensor3<S>&` converts implicitly to the latter.
template <class S>
using TensorView3 = Eigen::TensorMap<Tensor3<S>>;
template <class S>
using ConstTensorView3 = Eigen::TensorMap<const Tensor3<S>>;

/// Row-major dynamic matrix and its maps (the GEMM view of a feature map).
template <class S>
using RowMatrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class S>
using RowMatrixMap = Eigen::Map<RowMatrix<S>>;
template <class S>
using ConstRowMatrixMap = Eigen::Map<const RowMatrix<S>>;

/// Read-only view of a tensor (or of a mutable view).
template <class S>
[[nodiscard]] inline ConstTensorView3<S> cview(const Tensor3<S>& t) {
  return ConstTensorView3<S>(t.data(), t.dimension(0), t.dimension(1), t.dimension(2));
}
template <class S>
[[nodiscard]] inline ConstTensorView3<S> cview(const TensorView3<S>& t) {
  return ConstTensorView3<S>(t.data(), t.dimension(0), t.dimension(1), t.dimension(2));
}

/// The C × (H·W) row-major matrix view of a (C, H, W) map.
template <class S>
[[nodiscard]] inline RowMatrixMap<S> as_matrix(Tensor3<S>& t) {
  return RowMatrixMap<S>(t.data(), t.dimension(0), t.dimension(1) * t.dimension(2));
}
template <class S>
[[nodiscard]] inline ConstRowMatrixMap<S> as_matrix(ConstTensorView3<S> t) {
  return ConstRowMatrixMap<S>(t.data(), t.dimension(0), t.dimension(1) * t.dimension(2));
}

/// Resizes `t` to (c, h, w); storage is reallocated only when the total size changes.
template <class S>
inline void ensure_shape(Tensor3<S>& t, Index c, Index h, Index w) {
  if (t.dimension(0) != c || t.dimension(1) != h || t.dimension(2) != w) t.resize(c, h, w);
}

/// "(C, H, W)" for messages.
template <class T>
[[nodiscard]] inline std::string shape_string(const T& t) {
  std::string s = "(";
  for (int i = 0; i < T::NumIndices; ++i) s += (i ? ", " : "") + std::to_string(t.dimension(i));
  return s + ")";
}

/// A heap buffer of scalars aligned to 64 bytes (a cache line, and enough for any SIMD load Eigen issues). It grows
/// on request and never shrinks; growing does not preserve the contents.
template <class S>
class AlignedBuffer {
 public:
  static constexpr std::size_t kAlignment = 64;

  AlignedBuffer() = default;
  AlignedBuffer(const AlignedBuffer&) = delete;
  AlignedBuffer& operator=(const AlignedBuffer&) = delete;
  AlignedBuffer(AlignedBuffer&& o) noexcept : data_(std::exchange(o.data_, nullptr)), size_(std::exchange(o.size_, 0)) {}
  AlignedBuffer& operator=(AlignedBuffer&& o) noexcept {
    if (this != &o) {
      release();
      data_ = std::exchange(o.data_, nullptr);
      size_ = std::exchange(o.size_, 0);
    }
    return *this;
  }
  ~AlignedBuffer() { release(); }

  /// Makes room for at least `n` scalars. Returns true when it had to allocate.
  bool reserve(std::size_t n) {
    if (n <= size_) return false;
    release();
    data_ = static_cast<S*>(::operator new(n * sizeof(S), std::align_val_t{kAlignment}));
    size_ = n;
    return true;
  }
  [[nodiscard]] S* data() noexcept { return data_; }
  [[nodiscard]] const S* data() const noexcept { return data_; }
  [[nodiscard]] std::size_t size() const noexcept { return size_; }

 private:
  void release() noexcept {
    if (data_ != nullptr) ::operator delete(data_, std::align_val_t{kAlignment});
    data_ = nullptr;
    size_ = 0;
  }
  S* data_ = nullptr;
  std::size_t size_ = 0;
};

namespace detail {
/// Packing buffers for one GEMM caller (see detail/gemm.hpp).
template <class S>
struct GemmScratch {
  AlignedBuffer<S> block_a;
  AlignedBuffer<S> block_b;
};
}  // namespace detail

/// Scratch memory of the nn/ kernels, sized on first use and reused afterwards.
///
/// - **Slot scratch** (`scratch(slot, n)`, `gemm_scratch(slot)`): one private buffer per thread of the pool (slot 0
///   is the calling thread), used by the tasks of a parallel loop (im2col tiles, GEMM packing).
/// - **Arena** (`Frame`): stack-like memory for the intermediate maps of one layer call on the calling thread. A
///   `Frame` hands out pointers that stay valid until it is destroyed; blocks are never moved, so a repeated
///   sequence of requests is served from the same memory without allocating.
///
/// `allocations()` counts the heap allocations the workspace has made, so a caller (or a test) can check that a
/// warmed-up loop adds none. A workspace belongs to one caller at a time (it is not thread-safe itself; the slots
/// are what its pool's workers use).
template <class S>
class Workspace {
 public:
  /// `pool` (optional, not owned) parallelises the kernels that take this workspace; null means one thread.
  explicit Workspace(ThreadPool* pool = nullptr)
      : pool_(pool),
        slot_scratch_(static_cast<std::size_t>(pool != nullptr ? pool->size() : 1)),
        gemm_scratch_(static_cast<std::size_t>(pool != nullptr ? pool->size() : 1)) {
    arena_.reserve(64);  // the block list itself never reallocates in practice
  }

  Workspace(const Workspace&) = delete;
  Workspace& operator=(const Workspace&) = delete;

  [[nodiscard]] ThreadPool* pool() const noexcept { return pool_; }
  /// Number of slots (threads that may run kernel tasks at once).
  [[nodiscard]] int slots() const noexcept { return static_cast<int>(slot_scratch_.size()); }

  /// At least `n` scalars private to `slot`; contents are not preserved across calls.
  [[nodiscard]] S* scratch(int slot, std::size_t n) {
    if (slot_scratch_[static_cast<std::size_t>(slot)].reserve(n)) allocations_.fetch_add(1, std::memory_order_relaxed);
    return slot_scratch_[static_cast<std::size_t>(slot)].data();
  }
  [[nodiscard]] detail::GemmScratch<S>& gemm_scratch(int slot) { return gemm_scratch_[static_cast<std::size_t>(slot)]; }
  /// Called by the GEMM wrapper when it grows a packing buffer.
  void count_allocation() noexcept { allocations_.fetch_add(1, std::memory_order_relaxed); }
  [[nodiscard]] std::size_t allocations() const noexcept { return allocations_.load(std::memory_order_relaxed); }

  /// A scope of arena memory; everything it handed out is released (for reuse) when it is destroyed. Frames nest
  /// (LIFO).
  class Frame {
   public:
    explicit Frame(Workspace& ws) : ws_(ws), block_(ws.arena_block_), offset_(ws.arena_offset_) {}
    Frame(const Frame&) = delete;
    Frame& operator=(const Frame&) = delete;
    ~Frame() {
      ws_.arena_block_ = block_;
      ws_.arena_offset_ = offset_;
    }
    /// `n` scalars, 64-byte aligned, valid until this frame ends.
    [[nodiscard]] S* alloc(std::size_t n) { return ws_.arena_alloc(n); }
    /// A (c, h, w) map in arena memory (uninitialised).
    [[nodiscard]] TensorView3<S> tensor(Index c, Index h, Index w) {
      return TensorView3<S>(alloc(static_cast<std::size_t>(c * h * w)), c, h, w);
    }

   private:
    Workspace& ws_;
    std::size_t block_;
    std::size_t offset_;
  };

 private:
  S* arena_alloc(std::size_t n) {
    constexpr std::size_t kAlign = AlignedBuffer<S>::kAlignment / sizeof(S) > 0 ? AlignedBuffer<S>::kAlignment / sizeof(S) : 1;
    n = (n + kAlign - 1) / kAlign * kAlign;
    while (arena_block_ < arena_.size()) {
      AlignedBuffer<S>& b = arena_[arena_block_];
      if (arena_offset_ + n <= b.size()) {
        S* p = b.data() + arena_offset_;
        arena_offset_ += n;
        return p;
      }
      ++arena_block_;  // the rest of this block stays unused in this frame
      arena_offset_ = 0;
    }
    // No block left with room: append one (at least 1 MiB of scalars, so few blocks are ever made).
    arena_.emplace_back();
    arena_.back().reserve(std::max<std::size_t>(n, (std::size_t{1} << 20) / sizeof(S)));
    count_allocation();
    arena_block_ = arena_.size() - 1;
    arena_offset_ = n;
    return arena_.back().data();
  }

  ThreadPool* pool_;
  std::vector<AlignedBuffer<S>> slot_scratch_;
  std::vector<detail::GemmScratch<S>> gemm_scratch_;
  std::vector<AlignedBuffer<S>> arena_;
  std::size_t arena_block_ = 0;
  std::size_t arena_offset_ = 0;
  std::atomic<std::size_t> allocations_{0};
};

FLOWSLAM_END_NAMESPACE
