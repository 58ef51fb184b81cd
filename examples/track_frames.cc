// Feeds a recorded sequence to the installed rba frontend frame by frame, reading each frame's
// camera pose back as it is tracked; links rba::frontend (OpenCV).
//
//   track_frames TYPE PATH [MAX_FRAMES]     (TYPE: tum, euroc, kitti, folder or video)
//
// Prints "timestamp x y z" (the camera centre in the map's world, the first keyframe's frame;
// monocular, so in the initialisation's arbitrary scale) for every tracked frame.
#include <cstdio>
#include <memory>
#include <string>

#include "frontend/dataset.h"
#include "frontend/slam_system.h"

int main(int argc, char** argv) {
  if (argc < 3 || argc > 4) {
    std::fprintf(stderr, "usage: %s TYPE PATH [MAX_FRAMES]\n", argv[0]);
    return 2;
  }
  rba::DatasetOptions dataset_options;
  dataset_options.type = argv[1];
  dataset_options.path = argv[2];
  if (argc == 4) dataset_options.last_frame = std::stoi(argv[3]) - 1;
  std::string error;
  std::unique_ptr<rba::Dataset> dataset;
  if (!rba::OpenDataset(dataset_options, &dataset, &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  std::unique_ptr<rba::SlamSystem> slam =
      rba::SlamSystem::Create(dataset->camera(), rba::SlamOptions(), nullptr, &error);
  if (slam == nullptr) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  size_t tracked = 0;
  for (size_t i = 0; i < dataset->size(); ++i) {
    cv::Mat gray;
    if (!dataset->LoadImage(i, &gray, &error)) {
      std::fprintf(stderr, "%s\n", error.c_str());
      return 1;
    }
    const rba::FrameResult result = slam->ProcessFrame(gray, dataset->timestamp(i));
    if (!result.tracked) continue;
    ++tracked;
    const Eigen::Vector3d& c = result.T_world_camera.t;
    std::printf("%.6f %.4f %.4f %.4f\n", dataset->timestamp(i), c.x(), c.y(), c.z());
  }
  rba::AdjustmentSummary summary;
  if (slam->initialised() && !slam->FinalAdjustment(&summary, &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  std::printf("%zu of %zu frames tracked, %zu keyframes, %zu landmarks\n", tracked, dataset->size(),
              slam->KeyframeTrajectory().size(), slam->map().num_landmarks());
  return tracked > 0 ? 0 : 1;
}
