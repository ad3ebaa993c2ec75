// SPDX-License-Identifier: BSD-3-Clause
// flowslam_render: render the synthetic suites (TartanAir folder format), their flow statistics, a
// contact sheet, or training-pair shards for the flow network.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/sim/sim.hpp"
#include "flowslam/sim/training_pairs.hpp"

namespace fs = std::filesystem;
namespace sim = flowslam::sim;

namespace {

const char* kUsage =
    "usage: flowslam_render --list\n"
    "       flowslam_render --sequence NAME --out DIR [--frames N] [--flow] [--flow-gt K,K,...] [--seed S] [--no-depth]\n"
    "       flowslam_render --suite tartan-like|fpv-like --out DIR [--frames N] [--flow] [--seed S]\n"
    "       flowslam_render (--sequence NAME | --suite SUITE) --stats [--stride K] [--gap K]   (JSON on stdout)\n"
    "       flowslam_render --contact-sheet FILE.png [--suite SUITE]\n"
    "       flowslam_render --training-pairs DIR [--pairs N] [--per-shard M] [--crop WxH] [--seed S]\n"
    "options: --flow-gt 1,2,4,8    also flow_gt/kK/I_J.png (KITTI 16-bit) from every 4th frame i to i + K, the\n"
    "                          layout of the hospital flow set (flowslam_flow --eval reads it)\n"
    "         --texture-dir DIR  use the images below DIR (recursively) as extra textures, also for --training-pairs\n"
    "         --quiet            no progress bar\n";

struct Args {
  bool list = false, flow = false, stats = false, quiet = false, no_depth = false;
  std::optional<std::string> sequence, suite, out, contact_sheet, training_pairs, texture_dir;
  std::optional<int> frames;
  std::optional<std::uint64_t> seed;
  std::vector<int> flow_gt_ks;
  int stride = 10, gap = 1, pairs = 1000, per_shard = 256, crop_w = 256, crop_h = 192;
};

[[noreturn]] void usage_error(const std::string& msg) {
  std::cerr << "flowslam_render: " << msg << "\n" << kUsage;
  std::exit(2);
}

int to_int(const std::string& flag, const std::string& v) {
  try {
    std::size_t pos = 0;
    const int x = std::stoi(v, &pos);
    if (pos != v.size()) throw std::invalid_argument(v);
    return x;
  } catch (const std::exception&) {
    usage_error(flag + " needs an integer, got '" + v + "'");
  }
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error(k + " needs a value");
      return argv[++i];
    };
    if (k == "--list") a.list = true;
    else if (k == "--flow") a.flow = true;
    else if (k == "--flow-gt") {
      std::stringstream list(value());
      for (std::string t; std::getline(list, t, ',');) a.flow_gt_ks.push_back(to_int(k, t));
    }
    else if (k == "--stats") a.stats = true;
    else if (k == "--quiet") a.quiet = true;
    else if (k == "--no-depth") a.no_depth = true;
    else if (k == "--sequence") a.sequence = value();
    else if (k == "--suite") a.suite = value();
    else if (k == "--out") a.out = value();
    else if (k == "--contact-sheet") a.contact_sheet = value();
    else if (k == "--training-pairs") a.training_pairs = value();
    else if (k == "--texture-dir") a.texture_dir = value();
    else if (k == "--frames") a.frames = to_int(k, value());
    else if (k == "--stride") a.stride = to_int(k, value());
    else if (k == "--gap") a.gap = to_int(k, value());
    else if (k == "--pairs") a.pairs = to_int(k, value());
    else if (k == "--per-shard") a.per_shard = to_int(k, value());
    else if (k == "--seed") {
      const std::string v = value();
      try {
        std::size_t pos = 0;
        a.seed = std::stoull(v, &pos);
        if (pos != v.size()) throw std::invalid_argument(v);
      } catch (const std::exception&) {
        usage_error("--seed needs a non-negative integer, got '" + v + "'");
      }
    } else if (k == "--crop") {
      const std::string v = value();
      const auto x = v.find('x');
      if (x == std::string::npos) usage_error("--crop needs WxH");
      a.crop_w = to_int(k, v.substr(0, x));
      a.crop_h = to_int(k, v.substr(x + 1));
    } else if (k == "-h" || k == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else {
      usage_error("unknown argument '" + k + "'");
    }
  }
  if (a.frames && *a.frames <= 0) usage_error("--frames must be > 0");
  if (a.stride <= 0 || a.gap <= 0) usage_error("--stride and --gap must be > 0");
  return a;
}

/// A one-line progress bar on stderr.
class Progress {
 public:
  Progress(std::string label, bool quiet) : label_(std::move(label)), quiet_(quiet), t0_(std::chrono::steady_clock::now()) {}
  void operator()(int done, int total) const {
    if (quiet_ || total <= 0) return;
    const int width = 30;
    const int fill = done * width / total;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    std::fprintf(stderr, "\r%-24s [%.*s%*s] %d/%d %.1fs", label_.c_str(), fill, "##############################",
                 width - fill, "", done, total, el);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  std::string label_;
  bool quiet_;
  std::chrono::steady_clock::time_point t0_;
};

std::vector<sim::SequenceSpec> selected(const Args& a) {
  std::vector<sim::SequenceSpec> v;
  if (a.sequence) v.push_back(sim::sequence_spec(*a.sequence, a.seed));
  else if (a.suite) {
    v = sim::suite(*a.suite);
    if (a.seed) for (auto& s : v) s.seed = sim::hash_coords(*a.seed, sim::hash_string(s.name));
  }
  std::vector<cv::Mat> tex;
  if (a.texture_dir) tex = sim::load_texture_folder(*a.texture_dir, 512);
  for (auto& s : v) {
    if (a.frames) s.frames = *a.frames;
    s.scene.image_textures = tex;
  }
  return v;
}

int list() {
  for (const auto& sn : sim::suite_names()) {
    std::cout << sn << ":\n";
    for (const auto& s : sim::suite(sn)) {
      std::printf("  %-24s %3d frames @ %2.0f Hz  %s\n", s.name.c_str(), s.frames, s.fps, s.description.c_str());
    }
  }
  return 0;
}

int contact_sheet(const Args& a) {
  std::vector<sim::SequenceSpec> specs;
  if (a.suite || a.sequence) specs = selected(a);
  else
    for (const auto& sn : sim::suite_names())
      for (auto& s : sim::suite(sn)) specs.push_back(s);
  const int cols = 4, tw = 200, th = 150, label = 18;
  cv::Mat sheet(static_cast<int>(specs.size()) * (th + label), cols * tw, CV_8U, cv::Scalar(255));
  Progress prog("contact sheet", a.quiet);
  for (std::size_t r = 0; r < specs.size(); ++r) {
    sim::SequenceGenerator gen(specs[r]);
    const int n = gen.size();
    cv::putText(sheet, specs[r].name + " - " + specs[r].description, cv::Point(4, static_cast<int>(r) * (th + label) + 13),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0), 1, cv::LINE_AA);
    for (int c = 0; c < cols; ++c) {
      const int i = std::min(n - 1, c * (n - 1) / (cols - 1));
      const sim::SimFrame f = gen.render(i);
      cv::Mat small;
      cv::resize(f.image, small, cv::Size(tw - 2, th - 2), 0, 0, cv::INTER_AREA);
      small.copyTo(sheet(cv::Rect(c * tw + 1, static_cast<int>(r) * (th + label) + label + 1, tw - 2, th - 2)));
    }
    prog(static_cast<int>(r) + 1, static_cast<int>(specs.size()));
  }
  if (!cv::imwrite(*a.contact_sheet, sheet)) throw flowslam::Error("cannot write " + *a.contact_sheet);
  std::cerr << "wrote " << *a.contact_sheet << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Args a = parse(argc, argv);
    if (a.list) return list();
    if (a.contact_sheet) return contact_sheet(a);
    if (a.training_pairs) {
      sim::TrainingPairOptions o;
      o.pairs = a.pairs;
      o.pairs_per_shard = a.per_shard;
      o.crop_width = a.crop_w;
      o.crop_height = a.crop_h;
      o.seed = a.seed.value_or(1);
      if (a.texture_dir) o.image_textures = sim::load_texture_folder(*a.texture_dir, o.texture_size);
      const Progress prog("training pairs", a.quiet);
      o.progress = [&](int d, int t) { prog(d, t); };
      sim::write_training_shards(*a.training_pairs, o);
      return 0;
    }
    if (!a.sequence && !a.suite) usage_error("give --list, --sequence, --suite, --contact-sheet or --training-pairs");
    if (a.sequence && a.suite) usage_error("--sequence and --suite exclude each other");
    const auto specs = selected(a);
    if (a.stats) {
      std::cout << "{\n";
      for (std::size_t k = 0; k < specs.size(); ++k) {
        sim::SequenceGenerator gen(specs[k]);
        const Progress prog(specs[k].name, a.quiet);
        const sim::FlowStats st = sim::flow_statistics(gen, a.stride, a.gap, [&](int d, int t) { prog(d, t); });
        std::cout << "  \"" << specs[k].name << "\": " << st.to_json() << (k + 1 < specs.size() ? ",\n" : "\n");
        std::cout.flush();
      }
      std::cout << "}\n";
      return 0;
    }
    if (!a.out) usage_error("--out DIR is required");
    for (const auto& s : specs) {
      const fs::path dir = a.sequence ? fs::path(*a.out) : fs::path(*a.out) / s.name;
      sim::SequenceGenerator gen(s);
      const Progress prog(s.name, a.quiet);
      sim::WriteOptions wo;
      wo.flow = a.flow;
      wo.flow_gt_ks = a.flow_gt_ks;
      wo.depth = !a.no_depth;
      wo.progress = [&](int d, int t) { prog(d, t); };
      sim::write_sequence(gen, dir, wo);
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "flowslam_render: " << e.what() << "\n";
    return 1;
  }
}
