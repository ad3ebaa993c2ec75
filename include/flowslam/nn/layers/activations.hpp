// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn/layers: pointwise activations (ReLU, tanh, sigmoid), in place on contiguous data.
#pragma once

#include <Eigen/Core>

#include "flowslam/nn/tensor.hpp"
#include "flowslam/version.hpp"

FLOWSLAM_BEGIN_NAMESPACE

/// A pointwise activation, also fused into convolutions (applied to each output tile while it is in cache).
enum class Activation { kNone, kRelu, kTanh, kSigmoid };

/// Applies `act` to n contiguous values in place. tanh and the logistic sigmoid use Eigen's vectorised
/// `tanh()`/`logistic()` (within a few ulp of std::tanh and 1/(1+e^{−x})).
template <class S>
inline void apply_activation(Activation act, S* data, Index n) {
  Eigen::Map<Eigen::Array<S, Eigen::Dynamic, 1>> a(data, n);
  switch (act) {
    case Activation::kNone: break;
    case Activation::kRelu: a = a.max(S(0)); break;
    case Activation::kTanh: a = a.tanh(); break;
    case Activation::kSigmoid: a = a.logistic(); break;
  }
}

/// Applies `act` to every element of a map in place.
template <class S>
inline void apply_activation(Activation act, TensorView3<S> t) {
  apply_activation(act, t.data(), t.size());
}
template <class S>
inline void apply_activation(Activation act, Tensor3<S>& t) {
  apply_activation(act, t.data(), t.size());
}

template <class S>
inline void relu_inplace(Tensor3<S>& t) { apply_activation(Activation::kRelu, t); }
template <class S>
inline void tanh_inplace(Tensor3<S>& t) { apply_activation(Activation::kTanh, t); }
template <class S>
inline void sigmoid_inplace(Tensor3<S>& t) { apply_activation(Activation::kSigmoid, t); }

FLOWSLAM_END_NAMESPACE
