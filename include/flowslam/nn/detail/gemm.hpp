// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn/detail: C += α·A·B through Eigen's sequential GEMM kernel, with packing buffers from a workspace.
#pragma once

#include <algorithm>
#include <cstddef>

#include <Eigen/Core>

#include "flowslam/nn/tensor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE
namespace detail {

/// Why not `C.noalias() += A * B`: Eigen's product front end allocates its packing panels on the heap whenever
/// they exceed EIGEN_STACK_ALLOCATION_LIMIT (128 KiB) — i.e. for every convolution of a real network — and, when the
/// consumer builds with OpenMP, picks thread-count-dependent blocking. Calling the same sequential kernel
/// (`general_matrix_matrix_product::run`, Eigen 3.4's Goto-style GEBP) with a blocking object whose panels live in
/// the caller's workspace keeps the per-frame path allocation-free and the summation order fixed. The internal API
/// is pinned to Eigen 3.4.x; any other version falls back to the public product (correct, but allocating).
#if EIGEN_VERSION_AT_LEAST(3, 4, 0) && !EIGEN_VERSION_AT_LEAST(3, 4, 90)
#define FLOWSLAM_NN_EIGEN_GEMM_INTERNAL 1
template <class S>
class WorkspaceBlocking : public Eigen::internal::level3_blocking<S, S> {
 public:
  WorkspaceBlocking(S* a, S* b, Index kc, Index mc, Index nc) {
    this->m_blockA = a;
    this->m_blockB = b;
    this->m_kc = kc;
    this->m_mc = mc;
    this->m_nc = nc;
  }
};
#endif

/// C (m × n, row-major, leading dimension ldc) += alpha · A (m × k) · B (k × n).
/// A and B are row-major (`LhsOrder`/`RhsOrder` = Eigen::RowMajor, leading dimension = row stride) or column-major
/// (leading dimension = column stride). `slot` selects the workspace's packing buffers (one per thread).
template <int LhsOrder, int RhsOrder, class S>
inline void gemm_accumulate(Index m, Index n, Index k, const S* a, Index lda, const S* b, Index ldb, S* c, Index ldc,
                            S alpha, Workspace<S>& ws, int slot) {
  if (m <= 0 || n <= 0 || k <= 0) return;
#ifdef FLOWSLAM_NN_EIGEN_GEMM_INTERNAL
  // A row-major result is computed as the column-major product Cᵀ = Bᵀ Aᵀ (what Eigen does itself); the
  // blocking is that of the transposed problem: "rows" n, "cols" m, depth k.
  Index kc = k;
  Index mc = n;
  Index nc = m;
  Eigen::internal::computeProductBlockingSizes<S, S, 1, Index>(kc, mc, nc, Index{1});
  GemmScratch<S>& g = ws.gemm_scratch(slot);
  if (g.block_a.reserve(static_cast<std::size_t>(kc * mc))) ws.count_allocation();
  if (g.block_b.reserve(static_cast<std::size_t>(kc * nc))) ws.count_allocation();
  WorkspaceBlocking<S> blocking(g.block_a.data(), g.block_b.data(), kc, mc, nc);
  Eigen::internal::general_matrix_matrix_product<Index, S, LhsOrder, false, S, RhsOrder, false, Eigen::RowMajor,
                                                 1>::run(m, n, k, a, lda, b, ldb, c, 1, ldc, alpha, blocking);
#else
  (void)ws;
  (void)slot;
  using LhsMat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, LhsOrder>;
  using RhsMat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, RhsOrder>;
  Eigen::Map<const LhsMat, 0, Eigen::OuterStride<>> am(a, m, k, Eigen::OuterStride<>(lda));
  Eigen::Map<const RhsMat, 0, Eigen::OuterStride<>> bm(b, k, n, Eigen::OuterStride<>(ldb));
  Eigen::Map<RowMatrix<S>, 0, Eigen::OuterStride<>> cm(c, m, n, Eigen::OuterStride<>(ldc));
  cm.noalias() += alpha * am * bm;
#endif
}

}  // namespace detail
FLOWSLAM_END_NAMESPACE
