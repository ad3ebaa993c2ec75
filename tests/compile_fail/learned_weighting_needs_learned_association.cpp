// SPDX-License-Identifier: BSD-3-Clause
// Compile-fail source: learned-confidence weighting over a descriptor association must not compile (the paper, end
// of §III). Built with FLOWSLAM_COMPILE_FAIL_CONTROL it instantiates the valid flow combination instead.
#include "flowslam/pipeline/presets.hpp"

namespace fs = flowslam;

#ifdef FLOWSLAM_COMPILE_FAIL_CONTROL
using Instantiated = fs::Slam<fs::FlowAssociation<fs::DisFlow>, fs::LearnedConfidenceWeighting, fs::CeresBackend>;
#else
using Instantiated = fs::Slam<fs::OrbMatching, fs::LearnedConfidenceWeighting, fs::CeresBackend>;
#endif

// sizeof instantiates the class template, and with it Slam's static_assert.
[[maybe_unused]] constexpr std::size_t kSize = sizeof(Instantiated);
