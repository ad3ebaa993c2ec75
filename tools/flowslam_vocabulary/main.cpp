// SPDX-License-Identifier: BSD-3-Clause
// flowslam_vocabulary: trains a DBoW2-style bag-of-words vocabulary on ORB features of synthetic and real images.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <iostream>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowslam/features/orb_extractor.hpp"
#include "flowslam/features/vocabulary.hpp"
#include "flowslam/sim/sequence.hpp"
#include "flowslam/sim/suites.hpp"

namespace fs = std::filesystem;
namespace sim = flowslam::sim;
using flowslam::Descriptor;
using flowslam::Vocabulary;

namespace {

const char* kUsage =
    "usage: flowslam_vocabulary [--synthetic N] [--images DIR]... [--k K] [--levels L] [--seed S]\n"
    "                           [--max-per-image M] [--per-scene F] [--max-side PX] [--threads T]\n"
    "                           [--crops] [--out FILE.bin] [--text FILE.txt] [--quiet]\n"
    "       flowslam_vocabulary --load FILE (--out FILE.bin | --text FILE.txt)   (convert; text or binary in)\n"
    "Trains on the ORB features (ORB-SLAM3 defaults: 1000 features, 8 levels, 1.2) of\n"
    "  --synthetic N   N images rendered by sim/ (default 0): suite templates with training seeds that no\n"
    "                  evaluation sequence uses, --per-scene F frames of each scene (default 8)\n"
    "  --images DIR    every png/jpg/jpeg/bmp/tif/tiff/pgm/ppm/webp under DIR (recursive, sorted; repeatable);\n"
    "                  images larger than --max-side (default 1024) px are shrunk, smaller than 96 px skipped;\n"
    "                  with --crops also its four quadrants and its centre (half size, native resolution)\n"
    "options: --k (10) --levels (5) --seed (1: training and scene seeds) --max-per-image (1000: evenly\n"
    "         spaced subset) --threads (1: OpenCV threads) --out (binary cache, Vocabulary::save_binary)\n"
    "         --text (DBoW2 / ORBvoc.txt text format). Progress goes to stderr.\n";

struct Args {
  int k = 10;
  int levels = 5;
  std::uint64_t seed = 1;
  int synthetic = 0;
  int per_scene = 8;
  int max_per_image = 1000;
  int max_side = 1024;
  int threads = 1;
  std::vector<std::string> images;
  std::optional<std::string> out, text, load;
  bool quiet = false;
  bool crops = false;
};

[[noreturn]] void usage_error(const std::string& msg) {
  std::cerr << "flowslam_vocabulary: " << msg << "\n" << kUsage;
  std::exit(2);
}

long long to_integer(const std::string& flag, const std::string& v, long long lo, long long hi) {
  try {
    std::size_t pos = 0;
    const long long x = std::stoll(v, &pos);
    if (pos != v.size() || x < lo || x > hi) throw std::invalid_argument(v);
    return x;
  } catch (const std::exception&) {
    usage_error(flag + " needs an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v +
                "'");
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
    if (k == "--help" || k == "-h") {
      std::cout << kUsage;
      std::exit(0);
    } else if (k == "--quiet") a.quiet = true;
    else if (k == "--crops") a.crops = true;
    else if (k == "--k") a.k = static_cast<int>(to_integer(k, value(), 2, 20));
    else if (k == "--levels") a.levels = static_cast<int>(to_integer(k, value(), 1, 10));
    else if (k == "--seed") a.seed = static_cast<std::uint64_t>(to_integer(k, value(), 0, (1LL << 62)));
    else if (k == "--synthetic") a.synthetic = static_cast<int>(to_integer(k, value(), 0, 1000000));
    else if (k == "--per-scene") a.per_scene = static_cast<int>(to_integer(k, value(), 1, 1000));
    else if (k == "--max-per-image") a.max_per_image = static_cast<int>(to_integer(k, value(), 1, 1000000));
    else if (k == "--max-side") a.max_side = static_cast<int>(to_integer(k, value(), 96, 100000));
    else if (k == "--threads") a.threads = static_cast<int>(to_integer(k, value(), 0, 1024));
    else if (k == "--images") a.images.push_back(value());
    else if (k == "--out") a.out = value();
    else if (k == "--text") a.text = value();
    else if (k == "--load") a.load = value();
    else usage_error("unknown argument '" + k + "'");
  }
  if (!a.out && !a.text) usage_error("nothing to write: give --out and/or --text");
  if (!a.load && a.synthetic == 0 && a.images.empty()) usage_error("no training images: give --synthetic N and/or --images DIR");
  return a;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// At most `m` descriptors, evenly spaced over the extractor's output (level by level, so every octave keeps its share).
std::vector<Descriptor> subsample(const std::vector<Descriptor>& d, int m) {
  const auto n = d.size();
  const auto cap = static_cast<std::size_t>(m);
  if (n <= cap) return d;
  std::vector<Descriptor> out;
  out.reserve(cap);
  for (std::size_t j = 0; j < cap; ++j) out.push_back(d[j * n / cap]);
  return out;
}

struct Collected {
  std::vector<std::vector<Descriptor>> images;
  std::size_t descriptors = 0;
  void add(std::vector<Descriptor> d) {
    if (d.empty()) return;
    descriptors += d.size();
    images.push_back(std::move(d));
  }
};

/// Renders `n` synthetic training images: scene s is the template suite sequence s mod T (both suites, so all scene
/// kinds and conditions occur) with the seed hash_coords(seed, "vocab", s, salt) instead of its own, so that its
/// layout, textures and motion differ from every evaluation sequence (whose seeds are FNV-1a of their names).
void collect_synthetic(const Args& a, flowslam::OrbExtractor& orb, Collected& c) {
  std::vector<sim::SequenceSpec> templates;
  for (const auto& name : sim::suite_names())
    for (auto& s : sim::suite(name)) templates.push_back(s);
  std::set<std::uint64_t> evaluation_seeds;
  for (const auto& t : templates) evaluation_seeds.insert(t.seed);
  constexpr std::uint64_t kVocabSalt = 0x766F636162ULL;  // "vocab"
  const int n_scenes = (a.synthetic + a.per_scene - 1) / a.per_scene;
  int done = 0;
  for (int s = 0; s < n_scenes; ++s) {
    const auto t0 = std::chrono::steady_clock::now();
    sim::SequenceSpec spec = templates[static_cast<std::size_t>(s) % templates.size()];
    std::uint64_t salt = 0;
    do {
      spec.seed = sim::hash_coords(a.seed, kVocabSalt, static_cast<std::uint64_t>(s), salt++);
    } while (evaluation_seeds.count(spec.seed) != 0);
    spec.name = "vocab_" + std::to_string(s) + "_" + spec.name;
    sim::SequenceGenerator gen(spec);
    const int frames = std::min(a.per_scene, a.synthetic - done);
    std::size_t n_desc = 0;
    for (int f = 0; f < frames; ++f) {
      // Frames spread evenly over the sequence (centres of `per_scene` equal slices).
      const int i = static_cast<int>((2LL * f + 1) * gen.size() / (2LL * a.per_scene));
      const sim::SimFrame frame = gen.render(i);
      auto d = subsample(orb.extract(frame.image).descriptors, a.max_per_image);
      n_desc += d.size();
      c.add(std::move(d));
    }
    done += frames;
    if (!a.quiet) {
      std::fprintf(stderr, "[synthetic %d/%d] scene %d/%d (%s, %s, seed %016llx): %d frames, %zu descriptors, %.1f s\n",
                   done, a.synthetic, s + 1, n_scenes, spec.name.c_str(), std::string(sim::to_string(spec.scene.kind)).c_str(),
                   static_cast<unsigned long long>(spec.seed), frames, n_desc, seconds_since(t0));
    }
  }
}

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  for (const char* e : {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp"})
    if (ext == e) return true;
  return false;
}

int collect_folder(const Args& a, const std::string& dir, flowslam::OrbExtractor& orb, Collected& c) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw flowslam::Error(dir + ": not a folder");
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir, fs::directory_options::skip_permission_denied)) {
    if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  int used = 0;
  for (const auto& p : files) {
    cv::Mat img = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
    if (img.empty() || std::min(img.cols, img.rows) < 96) {
      if (!a.quiet) std::fprintf(stderr, "[images] %s: skipped (%s)\n", p.string().c_str(), img.empty() ? "unreadable" : "smaller than 96 px");
      continue;
    }
    const int side = std::max(img.cols, img.rows);
    if (side > a.max_side) {
      const double s = static_cast<double>(a.max_side) / side;
      cv::Mat small;
      cv::resize(img, small, cv::Size(), s, s, cv::INTER_AREA);
      img = small;
    }
    auto d = subsample(orb.extract(img).descriptors, a.max_per_image);
    std::size_t n_desc = d.size();
    if (d.empty()) continue;
    c.add(std::move(d));
    int n_crops = 0;
    if (a.crops) {
      // The four quadrants and the centre, at native resolution: each gets the full feature budget, so a photo
      // contributes finer-scale and denser features than its whole view alone (one training "image" per crop).
      const int w = img.cols / 2, h = img.rows / 2;
      if (std::min(w, h) >= 160) {
        for (const cv::Rect r : {cv::Rect(0, 0, w, h), cv::Rect(w, 0, w, h), cv::Rect(0, h, w, h), cv::Rect(w, h, w, h),
                                 cv::Rect(w / 2, h / 2, w, h)}) {
          auto dc = subsample(orb.extract(img(r).clone()).descriptors, a.max_per_image);
          n_desc += dc.size();
          if (!dc.empty()) ++n_crops;
          c.add(std::move(dc));
        }
      }
    }
    if (!a.quiet) {
      std::fprintf(stderr, "[images] %s (%dx%d, %d crops): %zu descriptors\n", p.string().c_str(), img.cols, img.rows,
                   n_crops, n_desc);
    }
    ++used;
  }
  return used;
}

std::string file_size(const std::string& path) {
  std::error_code ec;
  const auto n = fs::file_size(path, ec);
  if (ec) return "?";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.2f MB", static_cast<double>(n) / 1e6);
  return buf;
}

void save(const Args& a, const Vocabulary& voc) {
  if (a.out) {
    voc.save_binary(*a.out);
    const auto t0 = std::chrono::steady_clock::now();
    const Vocabulary back = Vocabulary::load_binary(*a.out);
    const double load_s = seconds_since(t0);
    if (!(back == voc)) throw flowslam::Error(*a.out + ": the binary file does not read back identically");
    std::fprintf(stderr, "wrote %s (%s, binary; reloads in %.3f s)\n", a.out->c_str(), file_size(*a.out).c_str(), load_s);
  }
  if (a.text) {
    voc.save_text(*a.text);
    std::fprintf(stderr, "wrote %s (%s, DBoW2 text)\n", a.text->c_str(), file_size(*a.text).c_str());
  }
}

void describe(const Vocabulary& voc) {
  std::fprintf(stderr, "vocabulary: k = %d, L = %d, %zu words, %zu nodes (root included), weighting %d, scoring %d\n",
               voc.branching(), voc.depth(), voc.size(), voc.node_count(), static_cast<int>(voc.weighting()),
               static_cast<int>(voc.scoring()));
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parse(argc, argv);
  try {
    cv::setNumThreads(a.threads);
    if (a.load) {
      Vocabulary voc;
      try {
        voc = Vocabulary::load_binary(*a.load);
      } catch (const flowslam::Error&) {
        voc = Vocabulary::load_text(*a.load);  // not a binary cache: the DBoW2 text format
      }
      describe(voc);
      save(a, voc);
      return 0;
    }
    const auto t_start = std::chrono::steady_clock::now();
    flowslam::OrbExtractor orb;  // ORB-SLAM3 defaults: 1000 features, 8 levels, scale 1.2, FAST 20 / 7
    Collected c;
    if (a.synthetic > 0) collect_synthetic(a, orb, c);
    const std::size_t n_synthetic = c.images.size();
    const std::size_t d_synthetic = c.descriptors;
    for (const auto& dir : a.images) {
      const std::size_t before = c.descriptors;
      const int used = collect_folder(a, dir, orb, c);
      std::fprintf(stderr, "[images] %s: %d images, %zu descriptors\n", dir.c_str(), used, c.descriptors - before);
    }
    const double extract_s = seconds_since(t_start);
    std::fprintf(stderr, "collected %zu images (%zu synthetic, %zu from folders), %zu descriptors (%zu synthetic) in %.1f s\n",
                 c.images.size(), n_synthetic, c.images.size() - n_synthetic, c.descriptors, d_synthetic, extract_s);
    flowslam::VocabularyParams p;
    p.branching = a.k;
    p.depth = a.levels;
    p.seed = a.seed;
    std::fprintf(stderr, "training k = %d, L = %d, seed %llu ...\n", a.k, a.levels, static_cast<unsigned long long>(a.seed));
    const auto t_train = std::chrono::steady_clock::now();
    const Vocabulary voc = Vocabulary::train(c.images, p);
    const double train_s = seconds_since(t_train);
    std::fprintf(stderr, "trained in %.1f s (total %.1f s)\n", train_s, seconds_since(t_start));
    describe(voc);
    save(a, voc);
  } catch (const std::exception& e) {
    std::cerr << "flowslam_vocabulary: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
