// rba_scism_schedule: what SCISM's bookkeeping costs as the map grows (issue 15). For each size,
// a seeded synthetic scene (a broad tree, at most --max_children children per keyframe) is
// handed to a ScismSchedule as if its newest keyframe had just arrived, and each kind of event
// is timed on it: the first start (partition rebuilt, bulk and local requests built), the local
// adjustment finishing while the bulk runs (case 1: the per-keyframe path), the bulk finishing,
// and the local finishing after it (case 3: rebuild, bulk restarted). ComputePartition alone is
// timed too. Nothing is solved. One CSV line per size to stdout (median of --repeats runs of
// each event, milliseconds).
//
//   rba_scism_schedule --keyframes=100,300,1000 [--retain_bulk --retain_local]
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "rba/map.h"
#include "rba/synthetic_scene.h"
#include "split_map/partition.h"
#include "split_map/scism_schedule.h"

DEFINE_string(keyframes, "100,300,1000", "Comma-separated list of keyframe counts (>= 2).");
DEFINE_int32(max_children, 8, "The parent rule's bound on children per keyframe.");
DEFINE_int32(repeats, 5, "Runs of each event per size (the median is printed).");
DEFINE_bool(retain_bulk, false, "ScismOptions::retain_bulk_measurements.");
DEFINE_bool(retain_local, false, "ScismOptions::retain_local_measurements.");
DEFINE_uint64(seed, 1, "Seed of the synthetic scene.");

namespace rba {
namespace {

bool ParseSizes(const std::string& text, std::vector<int>* out) {
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    size_t used = 0;
    int value = 0;
    try {
      value = std::stoi(item, &used);
    } catch (const std::exception&) {
      return false;
    }
    if (used != item.size() || value < 2) return false;
    out->push_back(value);
  }
  return !out->empty();
}

template <typename F>
double Milliseconds(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

int Run() {
  std::vector<int> sizes;
  if (!ParseSizes(FLAGS_keyframes, &sizes)) {
    std::cerr << "rba_scism_schedule: --keyframes must be a comma-separated list of integers "
                 ">= 2, got '"
              << FLAGS_keyframes << "'\n";
    return 1;
  }
  if (FLAGS_repeats < 1) {
    std::cerr << "rba_scism_schedule: --repeats must be >= 1, got " << FLAGS_repeats << "\n";
    return 1;
  }
  ScismOptions options;
  options.retain_bulk_measurements = FLAGS_retain_bulk;
  options.retain_local_measurements = FLAGS_retain_local;
  std::cout << "keyframes,landmarks,measurements,local_keyframes,local_measurements,"
               "partition_ms,start_ms,case1_ms,bulk_finished_ms,case3_ms\n";
  for (int size : sizes) {
    SyntheticSceneOptions scene_options;
    scene_options.num_keyframes = size;
    scene_options.outlier_fraction = 0.05;
    scene_options.tree.max_children = FLAGS_max_children;
    scene_options.seed = FLAGS_seed;
    SyntheticScene scene;
    std::string error;
    if (!GenerateSyntheticScene(scene_options, &scene, &error)) {
      std::cerr << "rba_scism_schedule: keyframes " << size << ": " << error << "\n";
      return 1;
    }
    const Map& map = scene.map;
    for (size_t m = 0; m < map.num_measurements(); ++m) {
      scene.map.mutable_measurement(m).outlier = scene.outlier[m];
    }
    const KeyframeId newest = static_cast<KeyframeId>(map.num_keyframes() - 1);
    std::vector<double> partition_ms, start_ms, case1_ms, bulk_ms, case3_ms;
    size_t local_keyframes = 0, local_measurements = 0;
    for (int r = 0; r < FLAGS_repeats; ++r) {
      partition_ms.push_back(
          Milliseconds([&] { ComputePartition(map, newest, options.partition); }));
      ScismSchedule schedule(options);
      start_ms.push_back(Milliseconds([&] { schedule.OnKeyframeAdded(map, newest); }));
      CHECK(schedule.bulk_running()) << "the scene is too small for a bulk adjustment";
      case1_ms.push_back(Milliseconds([&] { schedule.OnLocalFinished(map); }));
      CHECK_EQ(schedule.case_taken(), 1);
      local_keyframes = schedule.local_request().keyframes.size();
      local_measurements = schedule.local_request().selection.measurements.size();
      bulk_ms.push_back(Milliseconds([&] { schedule.OnBulkFinished(map); }));
      case3_ms.push_back(Milliseconds([&] { schedule.OnLocalFinished(map); }));
      CHECK_EQ(schedule.case_taken(), 3);
    }
    std::printf("%d,%zu,%zu,%zu,%zu,%.3f,%.3f,%.3f,%.3f,%.3f\n", size, map.num_landmarks(),
                map.num_measurements(), local_keyframes, local_measurements, Median(partition_ms),
                Median(start_ms), Median(case1_ms), Median(bulk_ms), Median(case3_ms));
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  google::InitGoogleLogging(argv[0]);
  gflags::ParseCommandLineFlags(&argc, &argv, true);
  return rba::Run();
}
