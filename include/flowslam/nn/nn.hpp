// SPDX-License-Identifier: BSD-3-Clause
// flowslam/nn: umbrella header of the Eigen neural-network kernels (Eigen and its Tensor module only).
#pragma once

#include "flowslam/nn/basic_encoder.hpp"
#include "flowslam/nn/convgru.hpp"
#include "flowslam/nn/correlation.hpp"
#include "flowslam/nn/layers/activations.hpp"
#include "flowslam/nn/layers/conv2d.hpp"
#include "flowslam/nn/layers/norm.hpp"
#include "flowslam/nn/layers/pooling.hpp"
#include "flowslam/nn/layers/residual_block.hpp"
#include "flowslam/nn/layers/upsample.hpp"
#include "flowslam/nn/safetensors.hpp"
#include "flowslam/nn/tensor.hpp"
#include "flowslam/nn/thread_pool.hpp"
