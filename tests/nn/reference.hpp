// SPDX-License-Identifier: BSD-3-Clause
// Test support for nn/: naive direct implementations (double precision, straight from the defining formulas) and
// random tensors.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "flowslam/nn/tensor.hpp"

namespace flowslam::nn_test {

using flowslam::Index;

/// A dense (C, H, W) double array for references.
struct Map3 {
  Index c = 0, h = 0, w = 0;
  std::vector<double> v;
  Map3() = default;
  Map3(Index c_, Index h_, Index w_) : c(c_), h(h_), w(w_), v(static_cast<std::size_t>(c_ * h_ * w_), 0.0) {}
  double& operator()(Index ci, Index y, Index x) { return v[static_cast<std::size_t>((ci * h + y) * w + x)]; }
  double operator()(Index ci, Index y, Index x) const { return v[static_cast<std::size_t>((ci * h + y) * w + x)]; }
  /// Zero outside the map (zero padding).
  double at(Index ci, Index y, Index x) const { return (y < 0 || y >= h || x < 0 || x >= w) ? 0.0 : (*this)(ci, y, x); }
};

template <class S>
Map3 to_map(const Tensor3<S>& t) {
  Map3 m(t.dimension(0), t.dimension(1), t.dimension(2));
  for (Index i = 0; i < t.size(); ++i) m.v[static_cast<std::size_t>(i)] = static_cast<double>(t.data()[i]);
  return m;
}

template <class S>
Tensor3<S> to_tensor(const Map3& m) {
  Tensor3<S> t(m.c, m.h, m.w);
  for (Index i = 0; i < t.size(); ++i) t.data()[i] = static_cast<S>(m.v[static_cast<std::size_t>(i)]);
  return t;
}

template <class T>
void fill_uniform(T& t, std::mt19937& rng, double lo = -1.0, double hi = 1.0) {
  std::uniform_real_distribution<double> u(lo, hi);
  for (Index i = 0; i < t.size(); ++i) t.data()[i] = static_cast<typename T::Scalar>(u(rng));
}

/// Naive convolution (torch.nn.Conv2d): out[o, oy, ox] = b[o] + Σ_{c, i, j} w[o, c, i, j] · in[g·Cg + c,
/// oy·s + i·d − p, ox·s + j·d − p], zero outside, g = o / (O / groups).
template <class S>
Map3 conv2d_naive(const Map3& in, const Tensor4<S>& w, const Tensor1<S>* b, int s, int p, int d, int groups) {
  const Index O = w.dimension(0), Cg = w.dimension(1), kh = w.dimension(2), kw = w.dimension(3);
  const Index Ho = (in.h + 2 * p - d * (kh - 1) - 1) / s + 1;
  const Index Wo = (in.w + 2 * p - d * (kw - 1) - 1) / s + 1;
  const Index Og = O / groups;
  Map3 out(O, Ho, Wo);
  for (Index o = 0; o < O; ++o) {
    const Index g = o / Og;
    for (Index oy = 0; oy < Ho; ++oy)
      for (Index ox = 0; ox < Wo; ++ox) {
        double acc = (b != nullptr && b->size() > 0) ? static_cast<double>((*b)(o)) : 0.0;
        for (Index c = 0; c < Cg; ++c)
          for (Index i = 0; i < kh; ++i)
            for (Index j = 0; j < kw; ++j)
              acc += static_cast<double>(w(o, c, i, j)) * in.at(g * Cg + c, oy * s + i * d - p, ox * s + j * d - p);
        out(o, oy, ox) = acc;
      }
  }
  return out;
}

inline void relu_naive(Map3& m) {
  for (double& x : m.v) x = std::max(x, 0.0);
}

/// Instance normalisation: per channel, (x − mean) / sqrt(var + eps), var the population variance.
inline void instance_norm_naive(Map3& m, double eps = 1e-5) {
  const Index n = m.h * m.w;
  for (Index c = 0; c < m.c; ++c) {
    double mean = 0.0;
    for (Index k = 0; k < n; ++k) mean += m.v[static_cast<std::size_t>(c * n + k)];
    mean /= static_cast<double>(n);
    double var = 0.0;
    for (Index k = 0; k < n; ++k) {
      const double dlt = m.v[static_cast<std::size_t>(c * n + k)] - mean;
      var += dlt * dlt;
    }
    var /= static_cast<double>(n);
    for (Index k = 0; k < n; ++k) {
      double& x = m.v[static_cast<std::size_t>(c * n + k)];
      x = (x - mean) / std::sqrt(var + eps);
    }
  }
}

inline double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

/// Channel concatenation [a, b].
inline Map3 concat(const Map3& a, const Map3& b) {
  Map3 r(a.c + b.c, a.h, a.w);
  std::copy(a.v.begin(), a.v.end(), r.v.begin());
  std::copy(b.v.begin(), b.v.end(), r.v.begin() + static_cast<std::ptrdiff_t>(a.v.size()));
  return r;
}

/// Bilinear sample of channel `c` at (x, y) with zero outside — grid_sample(align_corners=True, zeros) written
/// out: Σ over the four integer neighbours of weight × value.
inline double bilinear_zero(const Map3& m, Index c, double x, double y) {
  const double x0 = std::floor(x), y0 = std::floor(y);
  const double ax = x - x0, ay = y - y0;
  const auto xi = static_cast<Index>(x0), yi = static_cast<Index>(y0);
  return (1 - ax) * (1 - ay) * m.at(c, yi, xi) + ax * (1 - ay) * m.at(c, yi, xi + 1) +
         (1 - ax) * ay * m.at(c, yi + 1, xi) + ax * ay * m.at(c, yi + 1, xi + 1);
}

/// A fresh empty directory under the system temp dir.
inline std::filesystem::path temp_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flowslam_nn_" + name + "_" + std::to_string(std::random_device{}()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

/// max |a − b| over all elements.
template <class S>
double max_abs_diff(const Tensor3<S>& a, const Map3& b) {
  double m = 0.0;
  for (Index i = 0; i < a.size(); ++i)
    m = std::max(m, std::abs(static_cast<double>(a.data()[i]) - b.v[static_cast<std::size_t>(i)]));
  return m;
}

/// max |a − b| / (1 + |b|): a relative error that stays meaningful near zero.
template <class S>
double max_rel_diff(const Tensor3<S>& a, const Map3& b) {
  double m = 0.0;
  for (Index i = 0; i < a.size(); ++i) {
    const double r = b.v[static_cast<std::size_t>(i)];
    m = std::max(m, std::abs(static_cast<double>(a.data()[i]) - r) / (1.0 + std::abs(r)));
  }
  return m;
}

/// Tolerance on max_rel_diff for a kernel computed in S against a double reference.
template <class S>
constexpr double kRelTol = std::is_same_v<S, float> ? 2e-5 : 1e-12;

}  // namespace flowslam::nn_test
