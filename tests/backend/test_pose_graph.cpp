// SPDX-License-Identifier: BSD-3-Clause
// Tests of the Sim(3) essential-graph optimization: edge Jacobians (AutoDiff, central differences) and a drifting
// 30-keyframe loop closed by one loop edge.
#include <cmath>
#include <random>
#include <vector>

// Ceres headers first, glog's CHECK dropped, then Catch2 (see test_reprojection_cost.cpp).
#include <ceres/autodiff_cost_function.h>

#include "flowslam/backend/ceres/pose_graph.hpp"
#include "flowslam/backend/ceres/sim3_manifold.hpp"
#include "flowslam/backend/pose_graph.hpp"
#undef CHECK
#include <catch2/catch.hpp>

#include "flowslam/geometry/sim3.hpp"
#include "flowslam/testing/numeric_jacobian.hpp"

using namespace flowslam;

namespace {

using Vec8d = Eigen::Matrix<double, 8, 1>;
using Vec7d = Vec7<double>;
using RowMajor78 = Eigen::Matrix<double, 7, 8, Eigen::RowMajor>;

Sim3d random_sim3(std::mt19937& rng, double angle, double dist, double log_scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return Sim3d::exp((Vec7d() << dist * u(rng), dist * u(rng), dist * u(rng), angle * u(rng), angle * u(rng),
                     angle * u(rng), log_scale * u(rng))
                        .finished());
}

Vec8d params_of(const Sim3d& S) {
  Vec8d x;
  S.to_params(x.data());
  return x;
}

/// The edge residual for Jets: √w · Log(S_j_i · S_i_w · S_j_w⁻¹).
struct AutoDiffSim3Edge {
  Sim3d S_j_i;
  double sqrt_weight;
  template <typename T> bool operator()(const T* x_i, const T* x_j, T* residual) const {
    const Sim3<T> E = S_j_i.cast<T>() * Sim3<T>::from_params(x_i) * Sim3<T>::from_params(x_j).inverse();
    const Vec7<T> tau = E.log();
    for (int k = 0; k < 7; ++k) residual[k] = T(sqrt_weight) * tau(k);
    return true;
  }
};

/// Camera centre in the world frame of a camera-from-world similarity.
Vec3d centre(const Sim3d& S_c_w) { return S_c_w.inverse().translation(); }

/// A ring of n keyframes (radius 5 m, looking along the tangent), as S_cam_world with scale 1.
std::vector<Sim3d> ring(int n) {
  std::vector<Sim3d> out;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * k / n;
    const SO3d R_w_c = SO3d::exp(Vec3d(0.0, 0.0, a)) * SO3d::exp(Vec3d(-M_PI / 2, 0.0, 0.0));
    const Vec3d p_w(5.0 * std::cos(a), 5.0 * std::sin(a), 0.1 * std::sin(3.0 * a));
    out.push_back(Sim3d(1.0, R_w_c, p_w).inverse());
  }
  return out;
}

}  // namespace

TEST_CASE("Sim3EdgeCost: analytic Jacobians match AutoDiff and central differences", "[backend][posegraph][jacobian]") {
  std::mt19937 rng(17);
  const Sim3Manifold manifold;
  for (int trial = 0; trial < 40; ++trial) {
    const Sim3d S_i_w = random_sim3(rng, 2.0, 3.0, 1.0);
    const Sim3d S_j_w = random_sim3(rng, 2.0, 3.0, 1.0);
    // A measurement near the vertices' relative pose (residual up to ~0.5 per component).
    const Sim3d S_i_j = S_i_w * S_j_w.inverse() * random_sim3(rng, 0.3, 0.5, 0.3);
    const double weight = trial % 3 == 0 ? 1.0 : 0.5 + trial * 0.1;
    const Sim3EdgeCost cost(S_i_j, weight);
    ceres::AutoDiffCostFunction<AutoDiffSim3Edge, 7, 8, 8> autodiff(
        new AutoDiffSim3Edge{S_i_j.inverse(), std::sqrt(weight)});

    Vec8d x_i = params_of(S_i_w);
    Vec8d x_j = params_of(S_j_w);
    if (trial % 4 == 3) {
      x_i.head<4>() *= 0.7;  // non-unit blocks: from_params normalises, the Jacobians account for it
      x_j.head<4>() *= 1.4;
    }
    const double* params[2] = {x_i.data(), x_j.data()};
    Vec7d r, r_ad;
    RowMajor78 J_i, J_j, J_i_ad, J_j_ad;
    double* jac[2] = {J_i.data(), J_j.data()};
    double* jac_ad[2] = {J_i_ad.data(), J_j_ad.data()};
    REQUIRE(cost.Evaluate(params, r.data(), jac));
    REQUIRE(autodiff.Evaluate(params, r_ad.data(), jac_ad));
    CHECK((r - r_ad).cwiseAbs().maxCoeff() < 1e-10);
    CHECK(std::abs(cost.chi2(S_i_w, S_j_w) - r.squaredNorm()) < 1e-10 * (1.0 + r.squaredNorm()));
    const double scale = 1.0 + J_i_ad.cwiseAbs().maxCoeff() + J_j_ad.cwiseAbs().maxCoeff();
    CHECK((J_i - J_i_ad).cwiseAbs().maxCoeff() < 1e-9 * scale);
    CHECK((J_j - J_j_ad).cwiseAbs().maxCoeff() < 1e-9 * scale);

    // Central differences on the raw blocks.
    const auto r_of_i = [&](const Vec8d& y) {
      const double* p[2] = {y.data(), x_j.data()};
      Vec7d out;
      cost.Evaluate(p, out.data(), nullptr);
      return out;
    };
    const auto r_of_j = [&](const Vec8d& y) {
      const double* p[2] = {x_i.data(), y.data()};
      Vec7d out;
      cost.Evaluate(p, out.data(), nullptr);
      return out;
    };
    CHECK(check_jacobian(r_of_i, x_i, Mat<double, 7, 8>(J_i)) < 1e-6 * scale);
    CHECK(check_jacobian(r_of_j, x_j, Mat<double, 7, 8>(J_j)) < 1e-6 * scale);

    // On the manifold (right perturbations of the vertices): J · PlusJacobian.
    if (trial % 4 != 3) {
      Eigen::Matrix<double, 8, 7, Eigen::RowMajor> P_i, P_j;
      manifold.PlusJacobian(x_i.data(), P_i.data());
      manifold.PlusJacobian(x_j.data(), P_j.data());
      const auto r_of_S_i = [&](const Sim3d& S) { return r_of_i(params_of(S)); };
      const auto r_of_S_j = [&](const Sim3d& S) { return r_of_j(params_of(S)); };
      const Mat7<double> J_i_tangent = J_i * P_i;
      const Mat7<double> J_j_tangent = J_j * P_j;
      CHECK(check_jacobian(r_of_S_i, S_i_w, J_i_tangent) < 1e-6 * scale);
      CHECK(check_jacobian(r_of_S_j, S_j_w, J_j_tangent) < 1e-6 * scale);
      // The two tangent Jacobians are opposite (J_j = −J_i, see evaluate_sim3_edge).
      CHECK((J_i_tangent + J_j_tangent).cwiseAbs().maxCoeff() < 1e-12 * scale);
    }
  }
}

TEST_CASE("optimize_pose_graph: a drifting 30-keyframe loop closed by one loop edge", "[backend][posegraph]") {
  const int n = 30;
  const std::vector<Sim3d> truth = ring(n);
  // Odometry with a systematic drift: every relative measurement is 1 % too large in scale, rotated by 0.3° and
  // shifted by 1 cm, plus a little noise.
  std::mt19937 rng(5);
  const Vec7d bias = (Vec7d() << 0.01, -0.005, 0.008, 0.002, 0.004, -0.003, 0.01).finished();
  std::vector<Sim3d> odometry;  // S_{k, k+1}
  for (int k = 0; k + 1 < n; ++k) {
    const Sim3d rel = truth[static_cast<std::size_t>(k)] * truth[static_cast<std::size_t>(k + 1)].inverse();
    odometry.push_back(rel * Sim3d::exp(bias) * random_sim3(rng, 0.001, 0.002, 0.001));
  }

  Sim3PoseGraph graph;
  graph.add_vertex(truth[0], /*fixed=*/true);
  for (int k = 1; k < n; ++k) {
    // S_{k+1, w} = S_{k, k+1}⁻¹ · S_{k, w}: dead reckoning from the drifting odometry.
    const Sim3d S = odometry[static_cast<std::size_t>(k - 1)].inverse() * graph.S_cam_world.back();
    graph.add_vertex(S, false);
  }
  for (int k = 0; k + 1 < n; ++k) graph.add_edge(k, k + 1, odometry[static_cast<std::size_t>(k)]);
  // The loop edge: the last keyframe against the first, as the loop's Sim3 measures it (the truth here).
  graph.add_edge(n - 1, 0, truth[static_cast<std::size_t>(n - 1)] * truth[0].inverse());

  const Sim3PoseGraph before = graph;
  const auto errors = [&](const Sim3PoseGraph& g, double& max_centre, double& max_log_scale) {
    max_centre = 0.0;
    max_log_scale = 0.0;
    for (int k = 0; k < n; ++k) {
      const Sim3d& S = g.S_cam_world[static_cast<std::size_t>(k)];
      max_centre = std::max(max_centre, (centre(S) - centre(truth[static_cast<std::size_t>(k)])).norm());
      max_log_scale = std::max(max_log_scale, std::abs(std::log(S.scale())));
    }
  };
  double centre_before = 0, scale_before = 0;
  errors(before, centre_before, scale_before);
  REQUIRE(centre_before > 1.0);   // the dead-reckoned loop is far off...
  REQUIRE(scale_before > 0.25);   // ...and 1.01^29 ≈ 1.33 in scale

  const PoseGraphResult result = optimize_pose_graph(graph, PoseGraphConfig{});
  INFO("cost " << result.initial_cost << " -> " << result.final_cost << " in " << result.iterations << " iterations");
  CHECK(result.iterations > 0);
  CHECK(result.iterations <= 20);
  CHECK(std::abs(result.initial_cost - pose_graph_chi2(before)) < 1e-12);
  CHECK(std::abs(result.final_cost - pose_graph_chi2(graph)) < 1e-12);
  // Spread evenly over the m = 30 edges, the loop error e would leave m·‖e/m‖² = ‖e‖²/30; it does far better
  // (≈ 900×) because the loop's position gap is mostly the lever arm of small per-edge rotation and scale drift.
  CHECK(result.final_cost < result.initial_cost / 100.0);

  // The fixed vertex did not move, bit for bit.
  CHECK(graph.S_cam_world[0].matrix() == before.S_cam_world[0].matrix());

  // The error is spread: before, the loop edge held all of it; after, every edge holds a similar share.
  std::vector<double> share;
  for (const Sim3PoseGraph::Edge& e : graph.edges)
    share.push_back(Sim3EdgeCost(e.S_i_j, e.weight)
                        .chi2(graph.S_cam_world[static_cast<std::size_t>(e.i)],
                              graph.S_cam_world[static_cast<std::size_t>(e.j)]));
  const double loop_before = Sim3EdgeCost(before.edges.back().S_i_j, 1.0)
                                 .chi2(before.S_cam_world[static_cast<std::size_t>(n - 1)], before.S_cam_world[0]);
  CHECK(loop_before > 0.99 * result.initial_cost);
  const double mean = result.final_cost / static_cast<double>(share.size());
  for (const double s : share) CHECK(s < 4.0 * mean);
  CHECK(share.back() < 4.0 * mean);

  // And the keyframes are much closer to the truth, in position and in scale.
  double centre_after = 0, scale_after = 0;
  errors(graph, centre_after, scale_after);
  INFO("max centre error " << centre_before << " -> " << centre_after << ", max |log s| " << scale_before << " -> "
                           << scale_after);
  CHECK(centre_after < 0.2 * centre_before);
  CHECK(scale_after < 0.2 * scale_before);
}

TEST_CASE("optimize_pose_graph: fix_scale, several fixed vertices, isolated vertices, consistent graphs",
          "[backend][posegraph]") {
  const int n = 12;
  const std::vector<Sim3d> truth = ring(n);
  std::mt19937 rng(23);

  SECTION("consistent measurements: zero cost, nothing moves") {
    Sim3PoseGraph graph;
    for (int k = 0; k < n; ++k) graph.add_vertex(truth[static_cast<std::size_t>(k)], k == 0);
    for (int k = 0; k < n; ++k) graph.add_edge(k, (k + 1) % n, graph.relative(k, (k + 1) % n));
    const PoseGraphResult r = optimize_pose_graph(graph, PoseGraphConfig{});
    CHECK(r.initial_cost < 1e-20);
    CHECK(r.final_cost < 1e-20);
    for (int k = 0; k < n; ++k)
      CHECK((graph.S_cam_world[static_cast<std::size_t>(k)].matrix() - truth[static_cast<std::size_t>(k)].matrix())
                .cwiseAbs()
                .maxCoeff() < 1e-9);
  }

  SECTION("perturbed vertices, two fixed and one isolated; with and without fix_scale") {
    for (const bool fix_scale : {false, true}) {
      Sim3PoseGraph graph;
      for (int k = 0; k < n; ++k) {
        const Sim3d S = truth[static_cast<std::size_t>(k)];
        // Fixed: 0 and 6. The others start perturbed (in scale too).
        const bool fixed = k == 0 || k == 6;
        graph.add_vertex(fixed ? S : Sim3d(random_sim3(rng, 0.05, 0.1, 0.05) * S), fixed);
      }
      const int isolated = graph.add_vertex(random_sim3(rng, 1.0, 1.0, 0.5), false);
      for (int k = 0; k < n; ++k) {
        const std::size_t a = static_cast<std::size_t>(k), b = static_cast<std::size_t>((k + 1) % n);
        graph.add_edge(k, (k + 1) % n, truth[a] * truth[b].inverse());
        if (k % 3 == 0) {
          const std::size_t c = static_cast<std::size_t>((k + 4) % n);
          graph.add_edge(k, (k + 4) % n, truth[a] * truth[c].inverse(), 2.0);
        }
      }
      const Sim3PoseGraph before = graph;
      PoseGraphConfig config;
      config.fix_scale = fix_scale;
      const PoseGraphResult r = optimize_pose_graph(graph, config);
      INFO("fix_scale " << fix_scale << ": cost " << r.initial_cost << " -> " << r.final_cost);
      CHECK(r.final_cost < r.initial_cost);
      CHECK(graph.S_cam_world[0].matrix() == before.S_cam_world[0].matrix());
      CHECK(graph.S_cam_world[6].matrix() == before.S_cam_world[6].matrix());
      CHECK(graph.S_cam_world[static_cast<std::size_t>(isolated)].matrix() ==
            before.S_cam_world[static_cast<std::size_t>(isolated)].matrix());
      if (fix_scale) {
        // Scales are never touched (Exp with σ = 0 multiplies by exactly 1) and the cost cannot reach 0.
        for (int k = 0; k < n; ++k)
          CHECK(graph.S_cam_world[static_cast<std::size_t>(k)].scale() ==
                before.S_cam_world[static_cast<std::size_t>(k)].scale());
        CHECK(r.final_cost > 1e-8);
      } else {
        // Scale free, exact measurements and fixed vertices on the truth: the optimum is the truth.
        CHECK(r.final_cost < 1e-12);
        for (int k = 0; k < n; ++k)
          CHECK((graph.S_cam_world[static_cast<std::size_t>(k)].matrix() - truth[static_cast<std::size_t>(k)].matrix())
                    .cwiseAbs()
                    .maxCoeff() < 1e-6);
      }
    }
  }

  SECTION("no edges, or every vertex fixed: nothing runs") {
    Sim3PoseGraph graph;
    graph.add_vertex(truth[0], false);
    graph.add_vertex(truth[1], false);
    PoseGraphResult r = optimize_pose_graph(graph, PoseGraphConfig{});
    CHECK(r.iterations == 0);
    CHECK(r.initial_cost == 0.0);
    graph.fixed = {true, true};
    graph.add_edge(0, 1, Sim3d());
    r = optimize_pose_graph(graph, PoseGraphConfig{});
    CHECK(r.iterations == 0);
    CHECK(r.initial_cost > 0.0);
    CHECK(r.final_cost == r.initial_cost);
    CHECK(graph.S_cam_world[1].matrix() == truth[1].matrix());
  }
}
