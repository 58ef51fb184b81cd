// rba_render: renders a synthetic image sequence of the textured room, or of the street for
// --scenario=drive (frontend/synthetic_renderer.h), with exact ground truth, in the TUM layout
// (rgb/, rgb.txt, groundtruth.txt, calibration.yaml) and report.json, and prints what it wrote
// and the render time per frame. The files are written as one set (tools/output_set.h):
// report.json last with "complete": true, and the images of an earlier, longer render into the
// same folder removed.
//
//   rba_render --scenario=explore --frames=300 --out=/tmp/explore
//   rba_render --scenario=long --out=/tmp/long --noise=1 --width=320 --height=240
//   rba_render --scenario=drive --out=/tmp/drive   # 300 frames at 10 Hz, 1 m per frame
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <opencv2/core/version.hpp>
#include <string>

#include "frontend/synthetic_renderer.h"
#include "tools/json_report.h"
#include "tools/output_set.h"
#include "tools/tool_flags.h"

DEFINE_string(scenario, "explore",
              "Trajectory: explore, loops, turn90, long or kidnap (the room, 30 Hz), or drive "
              "(the street, 10 Hz).");
DEFINE_int32(frames, 0, "Number of frames (0: the scenario's default length).");
DEFINE_string(out, "", "Output directory (created if needed).");
DEFINE_uint64(seed, 1, "Texture and noise seed.");
DEFINE_double(noise, 1.0, "Gaussian pixel noise, gray levels.");
DEFINE_int32(width, 640, "Image width; the default camera is scaled to it.");
DEFINE_int32(height, 480, "Image height.");
DEFINE_int32(supersample, 2, "Rays per axis on geometric edges (1-4).");

namespace rba {
namespace {

int Fail(const std::string& message) {
  std::cerr << "rba_render: " << message << "\n";
  return 1;
}

int Run() {
  if (FLAGS_out.empty()) return Fail("--out=DIR is required");
  RenderScenario scenario;
  if (!ParseRenderScenario(FLAGS_scenario, &scenario)) {
    return Fail("unknown --scenario '" + FLAGS_scenario +
                "' (explore, loops, turn90, long, drive, kidnap)");
  }
  if (FLAGS_frames < 0) return Fail("--frames must be >= 0");
  RenderOptions options = DefaultRenderOptions(FLAGS_width, FLAGS_height);
  options.seed = FLAGS_seed;
  options.noise_sigma = FLAGS_noise;
  options.supersample = FLAGS_supersample;
  options.scene = ScenarioScene(scenario);
  std::string error;
  if (!options.Check(&error)) return Fail(error);
  OutputSet outputs(FLAGS_out, {"rgb/[0-9][0-9][0-9][0-9][0-9][0-9].png", "rgb.txt",
                                "groundtruth.txt", "calibration.yaml", "report.json"});
  if (!outputs.CheckWritable(&error)) return Fail("--out: " + error);

  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  const SyntheticRoom room(options);
  const double build_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const Trajectory trajectory = MakeTrajectory(scenario, FLAGS_frames);
  WriteSequenceStats stats;
  const SequenceFileSink sink = [&outputs](const std::string& name, const std::string& contents,
                                           std::string* sink_error) {
    return outputs.Add(name, contents, sink_error);
  };
  if (!WriteSequence(room, trajectory, options, sink, &error, &stats)) return Fail(error);
  JsonReport report;
  report.Set("scenario", RenderScenarioName(scenario));
  report.Set("scene", RenderSceneName(options.scene));
  report.Set("frames", stats.frames);
  report.Set("width", options.width);
  report.Set("height", options.height);
  report.Set("frame_rate", ScenarioFrameRate(scenario));
  report.Set("seed", static_cast<long long>(options.seed));
  report.Set("noise", options.noise_sigma);
  report.Set("supersample", options.supersample);
  if (!outputs.Commit("report.json", report, &error)) return Fail(error);

  const int n = std::max(stats.frames, 1);
  std::printf(
      "scenario %s (%s), %d frames of %dx%d at %g Hz (seed %llu, noise %.2f, supersample %d)\n",
      RenderScenarioName(scenario), RenderSceneName(options.scene), stats.frames, options.width,
      options.height, ScenarioFrameRate(scenario), static_cast<unsigned long long>(options.seed),
      options.noise_sigma, options.supersample);
  std::printf(
      "wrote %s/rgb/000000.png .. %06d.png, rgb.txt, groundtruth.txt, calibration.yaml, "
      "report.json\n",
      FLAGS_out.c_str(), std::max(stats.frames - 1, 0));
  std::printf("scene build %.3f s; render %.2f ms per frame; encode and write %.2f ms per frame\n",
              build_seconds, 1e3 * stats.render_seconds / n, 1e3 * stats.write_seconds / n);
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  rba::ParseToolFlags({"rba_render",
                       "Renders a synthetic image sequence with exact ground truth (TUM layout).\n"
                       "  rba_render --scenario=explore --frames=300 --out=DIR",
                       "OpenCV " CV_VERSION},
                      &argc, &argv);
  google::InitGoogleLogging(argv[0]);
  return rba::Run();
}
