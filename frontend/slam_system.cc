#include "frontend/slam_system.h"

#include <glog/logging.h>

#include <chrono>
#include <ctime>
#include <utility>

#include "frontend/ptam_adjuster.h"

namespace rba {
namespace {

double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

// The calling thread's CPU time.
double ThreadCpuMilliseconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * t.tv_sec + 1e-6 * t.tv_nsec;
}

}  // namespace

SlamSystem::SlamSystem(const Camera& camera, const SlamOptions& options,
                       MapAdjusterFactory adjuster_factory)
    : camera_(camera),
      options_(options),
      frontend_map_(camera, options.global_frame, options.orb),
      map_(frontend_map_.map()),
      initializer_(camera, options),
      tracker_(options),
      inserter_(options) {
  CHECK(camera.model == CameraModel::kPinholeRadTan);
  std::string error;
  CHECK(options_.Check(&error)) << error;
  // The map object lives as long as the system (initialisation assigns to it, never replaces
  // it), so the adjuster may keep its address.
  std::mutex* map_mutex = options_.threaded_mapping ? &mutex_ : nullptr;
  if (adjuster_factory) {
    adjuster_ = adjuster_factory(&map_, map_mutex);
    CHECK(adjuster_ != nullptr) << "the adjuster factory returned null";
  } else {
    adjuster_ = std::make_unique<PtamMapAdjuster>(&map_, map_mutex, PtamOptionsFrom(options_));
  }
  if (options_.threaded_mapping) mapper_ = std::thread([this] { MappingLoop(); });
}

std::unique_ptr<SlamSystem> SlamSystem::Create(const Camera& camera, const SlamOptions& options,
                                               MapAdjusterFactory adjuster_factory,
                                               std::string* error) {
  if (camera.model != CameraModel::kPinholeRadTan) {
    *error = "the SLAM frontend needs a pinhole radial-tangential camera";
    return nullptr;
  }
  if (!camera.Check(error) || !options.Check(error)) return nullptr;
  return std::make_unique<SlamSystem>(camera, options, std::move(adjuster_factory));
}

FrameResult SlamSystem::ProcessFrame(const cv::Mat& gray, double timestamp) {
  const auto first_lock_start = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_);
  const double first_lock_ms = MillisecondsSince(first_lock_start);
  ++frame_index_;
  current_timestamp_ = timestamp;
  if (!width_set_) {
    width_set_ = true;
    tracker_.SetImageWidth(gray.cols);
  }
  if (!initialised_) return TryInitialise(gray, timestamp);
  lock.unlock();

  FrameResult result;
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = ThreadCpuMilliseconds();
  // Detection reads only the image: outside the lock, beside the mapping thread.
  const ImagePyramid pyramid = ImagePyramid::Build(gray, options_.detector.num_levels);
  std::vector<Corner> corners = DetectCorners(pyramid, options_.detector);
  std::vector<CornerGrid> grids = MakeGrids(pyramid, corners);
  // Descriptors up front for the descriptor matcher; with both, only if the patches need them
  // (the tracker computes them then).
  CornerDescriptors descriptors;
  if (options_.matcher == LandmarkMatcher::kDescriptor) {
    descriptors = ComputeDescriptors(pyramid, corners, options_.orb);
  }
  // Waiting for the lock (the mapping thread holds it while it searches and culls) and
  // for the mapper is not tracking time.
  const auto wait_start = std::chrono::steady_clock::now();
  const double wait_cpu_start = ThreadCpuMilliseconds();
  lock.lock();
  const double lock_wait_ms = first_lock_ms + MillisecondsSince(wait_start);
  if (options_.threaded_mapping && options_.wait_for_mapper) {
    // Offline: hold the frame while three keyframes wait for the mapping thread, or two for
    // an adjuster's own threads (which do not signal queue_changed_: poll those).
    while (queue_.size() >= 3 || adjuster_->KeyframesBehind() >= 2 || triangulating_) {
      queue_changed_.wait_for(lock, std::chrono::milliseconds(2));
    }
  }
  const double wait_ms = MillisecondsSince(wait_start);
  const double wait_cpu_ms = ThreadCpuMilliseconds() - wait_cpu_start;
  ImageFeatures image{&pyramid, &corners, &grids, nullptr, nullptr};
  if (options_.matcher == LandmarkMatcher::kDescriptor) image.descriptors = &descriptors;
  if (options_.matcher == LandmarkMatcher::kBoth) image.lazy_descriptors = &descriptors;
  const TrackedFrame tracked = tracker_.Track(frontend_map_, image, queue_.size(), &result);
  double mapping_cpu_ms = 0.0;
  if (tracked.make_keyframe) {
    const auto keyframe_start = std::chrono::steady_clock::now();
    const double keyframe_cpu_start = ThreadCpuMilliseconds();
    // A keyframe always gets its corners' descriptors: the tracker's, or the mapping's
    // (MapKeyframe) if it did not need them.
    AddKeyframe(pyramid, std::move(corners), std::move(grids), tracked.descriptors, tracked.inliers,
                &result);
    result.mapping_ms = MillisecondsSince(keyframe_start);
    mapping_cpu_ms = ThreadCpuMilliseconds() - keyframe_cpu_start;
  }
  result.wait_ms = first_lock_ms + wait_ms;
  result.lock_wait_ms = lock_wait_ms;
  result.tracking_ms = MillisecondsSince(start) - result.mapping_ms - wait_ms;
  result.tracking_cpu_ms = ThreadCpuMilliseconds() - cpu_start - mapping_cpu_ms - wait_cpu_ms;
  result.map_keyframes = map_.num_keyframes();
  if (!tracked.tracked) return result;
  // After the keyframe's mapping, which may have adjusted the latest keyframe's pose.
  result.T_world_camera =
      map_.T_root_keyframe(tracker_.latest()) * tracker_.T_camera_latest().Inverse();
  if (options_.keep_frame_records) {
    TrackedFrameRecord record;
    record.timestamp = timestamp;
    record.keyframe = result.new_keyframe ? tracker_.latest() : kInvalidKeyframe;
    record.latest = tracker_.latest();
    record.T_camera_latest = tracker_.T_camera_latest();
    if (!result.new_keyframe) {  // A keyframe's measurements are in the map.
      record.matches.reserve(tracked.inliers.size());
      for (const FoundLandmark& f : tracked.inliers) {
        record.matches.push_back({f.landmark, static_cast<float>(f.pixel.x()),
                                  static_cast<float>(f.pixel.y()), static_cast<uint8_t>(f.level)});
      }
    }
    frame_records_.push_back(std::move(record));
  }
  return result;
}

FrameResult SlamSystem::TryInitialise(const cv::Mat& gray, double timestamp) {
  FrameResult result;
  result.state = TrackingState::kNotInitialised;
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = ThreadCpuMilliseconds();
  InitialMap initial;
  const bool done = initializer_.ProcessFrame(gray, timestamp, frame_index_, &initial);
  result.tracking_ms = MillisecondsSince(start);
  result.tracking_cpu_ms = ThreadCpuMilliseconds() - cpu_start;
  if (!done) {
    init_message_ = initializer_.message();
    result.message = init_message_;
    result.map_keyframes = map_.num_keyframes();
    return result;
  }
  AdoptInitialMap(initial, gray, timestamp);
  init_message_ = "initialised at frame " + std::to_string(frame_index_) + " from frame " +
                  std::to_string(initial.reference_frame) + " (" + initial.model + ", " +
                  std::to_string(map_.num_landmarks()) + " landmarks, median parallax " +
                  std::to_string(initial.median_parallax_deg) + " deg)";
  result.state = tracker_.state();
  result.tracked = true;
  result.initialised_here = true;
  result.new_keyframe = true;
  result.T_world_camera = map_.T_root_keyframe(1);
  result.message = init_message_;
  result.map_keyframes = map_.num_keyframes();
  if (options_.keep_frame_records) {
    frame_records_.push_back({timestamp, 1, 1, Rigid3d::Identity(), {}});
  }
  return result;
}

void SlamSystem::AdoptInitialMap(const InitialMap& initial, const cv::Mat& gray, double timestamp) {
  // Keyframe 0 is the reference frame, keyframe 1 this one.
  frontend_map_.Reset();
  map_.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map_.AddKeyframe(0, initial.twist_reference_current);
  map_.mutable_timestamp(0) = initial.reference_timestamp;
  map_.mutable_timestamp(1) = timestamp;
  frontend_map_.AddKeyframeImage(initial.reference_image, options_.detector);
  frontend_map_.AddKeyframeImage(gray, options_.detector);
  for (size_t i = 0; i < initial.points_reference.size(); ++i) {
    const LandmarkId id =
        frontend_map_.AddLandmark(0, initial.points_reference[i], initial.reference_pixels[i], 0);
    frontend_map_.AddMeasurement(id, 0, initial.reference_pixels[i], 0);
    frontend_map_.AddMeasurement(id, 1, initial.current_pixels[i], 0);
  }
  initialised_ = true;
  init_frame_ = frame_index_;
  // The motion model starts from the initialisation's own motion, spread over its frames.
  const Vector6d per_frame = LogSE3(map_.T_parent_keyframe(1).Inverse()) /
                             std::max(1, frame_index_ - initial.reference_frame);
  tracker_.Start(1, ExpSE3(per_frame));
}

bool SlamSystem::SeedMap(const cv::Mat& gray, double timestamp,
                         const std::vector<Eigen::Vector2d>& pixels,
                         const std::vector<Eigen::Vector3d>& points_camera) {
  CHECK_EQ(pixels.size(), points_camera.size());
  std::lock_guard<std::mutex> lock(mutex_);
  if (initialised_ || pixels.size() < 6) return false;
  ++frame_index_;
  frontend_map_.Reset();
  map_.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map_.mutable_timestamp(0) = timestamp;
  frontend_map_.AddKeyframeImage(gray, options_.detector);
  for (size_t i = 0; i < pixels.size(); ++i) {
    const LandmarkId id = frontend_map_.AddLandmark(0, points_camera[i], pixels[i], 0);
    frontend_map_.AddMeasurement(id, 0, pixels[i], 0);
  }
  initialised_ = true;
  init_frame_ = frame_index_;
  init_message_ = "seeded with " + std::to_string(pixels.size()) + " landmarks";
  tracker_.Start(0, Rigid3d::Identity());
  return true;
}

bool SlamSystem::LoadMap(Map map, const std::vector<cv::Mat>& keyframe_images, std::string* error) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (initialised_) {
    *error = "the system already has a map";
    return false;
  }
  const size_t keyframes = map.num_keyframes();
  if (!frontend_map_.Restore(std::move(map), keyframe_images, options_.detector, error)) {
    return false;
  }
  size_t landmarks = 0;
  for (const Landmark& landmark : map_.landmarks()) landmarks += landmark.removed ? 0 : 1;
  initialised_ = true;
  loaded_keyframes_ = keyframes;
  init_message_ = "loaded a map of " + std::to_string(keyframes) + " keyframes and " +
                  std::to_string(landmarks) + " landmarks";
  // Lost from the start: the first frame is relocalised against the whole map.
  tracker_.Start(static_cast<KeyframeId>(keyframes - 1), Rigid3d::Identity());
  tracker_.ForgetPose();
  return true;
}

void SlamSystem::AddKeyframe(const ImagePyramid& pyramid, std::vector<Corner> corners,
                             std::vector<CornerGrid> grids, const CornerDescriptors* descriptors,
                             const std::vector<FoundLandmark>& found, FrameResult* result) {
  const KeyframeId id = inserter_.AddKeyframe(
      &frontend_map_, tracker_.latest(), tracker_.T_latest_keyframe(), tracker_.T_camera_latest(),
      current_timestamp_, pyramid, std::move(corners), std::move(grids), descriptors, found);
  tracker_.OnKeyframeAdded(id);
  result->new_keyframe = true;
  const MappingJob job{id, MedianDepth(map_, found, tracker_.T_latest_keyframe())};
  if (options_.threaded_mapping) {
    queue_.push_back(job);
    queue_changed_.notify_all();
  } else {
    MapKeyframe(job, nullptr, result);
  }
}

void SlamSystem::MapKeyframe(const MappingJob& job, std::unique_lock<std::mutex>* lock,
                             FrameResult* result) {
  // Search the new keyframe for every other landmark that should be visible in it, then
  // triangulate new ones.
  const KeyframeId id = job.keyframe;
  KeyframeInsertion timing;
  timing.keyframe = id;
  timing.map_keyframes = map_.num_keyframes();
  auto start = std::chrono::steady_clock::now();
  auto lap = [&start] {
    const double ms = MillisecondsSince(start);
    start = std::chrono::steady_clock::now();
    return ms;
  };
  if (!frontend_map_.has_descriptors(id)) {
    // The keyframe's corner descriptors, left to the mapping by AddKeyframe so that the
    // tracker does not wait for them; threaded, without the lock (from copies: the tracker may
    // add keyframes meanwhile). Sequential, the same values at the same point of the run.
    const KeyframeImage& image = frontend_map_.image(id);
    if (lock == nullptr) {
      frontend_map_.SetKeyframeDescriptors(
          id, ComputeDescriptors(image.pyramid, image.corners, frontend_map_.orb()));
    } else {
      const ImagePyramid pyramid = image.pyramid;  // Shares the (immutable) level images.
      const std::vector<Corner> corners = image.corners;
      const OrbDescriptorOptions orb = frontend_map_.orb();
      lock->unlock();
      CornerDescriptors descriptors = ComputeDescriptors(pyramid, corners, orb);
      lock->lock();
      frontend_map_.SetKeyframeDescriptors(id, std::move(descriptors));
    }
  }
  timing.descriptors_ms = lap();
  inserter_.SearchKeyframe(&frontend_map_, id);
  timing.search_ms = lap();
  if (lock == nullptr) {
    inserter_.TriangulateNewLandmarks(&frontend_map_, id, job.median_depth);
  } else {
    // The epipolar scans, most of the insertion, without the lock: the tracker tracks beside
    // them (the plan holds copies of what they read).
    const TriangulationPlan plan =
        inserter_.PrepareTriangulation(frontend_map_, id, job.median_depth);
    triangulating_ = true;
    lock->unlock();
    const std::vector<NewLandmark> found = inserter_.MatchNewLandmarks(plan);
    lock->lock();
    triangulating_ = false;
    queue_changed_.notify_all();
    inserter_.AddNewLandmarks(plan, found, &frontend_map_);
  }
  timing.triangulate_ms = lap();

  // The adjustment, timed as the adjuster call. Sequential: adjust, then flag and cull with
  // the adjusted values. Threaded: flag and cull with the values of the adjustments so far,
  // then hand the keyframe over without the lock (the adjuster takes it itself; a threaded one
  // returns at once and adjusts in threads of its own).
  if (lock == nullptr) {
    adjuster_->OnKeyframeAdded(id);
    timing.adjuster_ms = lap();
    inserter_.FlagOutliersAndCullNear(camera_, &frontend_map_, id);
    timing.cull_ms = lap();
  } else {
    inserter_.FlagOutliersAndCullNear(camera_, &frontend_map_, id);
    timing.cull_ms = lap();
    lock->unlock();
    adjuster_->OnKeyframeAdded(id);
    timing.adjuster_ms = lap();
    lock->lock();
  }
  ba_ms_.push_back(timing.adjuster_ms);
  insertions_.push_back(timing);
  if (result != nullptr) result->ba_ms += timing.adjuster_ms;
}

void SlamSystem::MappingLoop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    queue_changed_.wait(lock, [this] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) return;  // Stopping, and nothing left to map.
    const MappingJob job = queue_.front();
    queue_.pop_front();
    mapping_busy_ = true;
    MapKeyframe(job, &lock, nullptr);
    mapping_busy_ = false;
    queue_changed_.notify_all();
  }
}

void SlamSystem::WaitForMapping(bool complete_adjustment_next) {
  if (options_.threaded_mapping) {
    std::unique_lock<std::mutex> lock(mutex_);
    queue_changed_.wait(lock, [this] { return queue_.empty() && !mapping_busy_; });
  }
  // Without the mutex: a threaded adjuster takes it to write its last results back.
  if (complete_adjustment_next) {
    adjuster_->FlushForCompleteAdjustment();
  } else {
    adjuster_->Flush();
  }
  // Each keyframe's check covers its local map and a slice of the rest (and, threaded, comes
  // before the hand-over, so the adjuster's last results are unchecked): check the whole map.
  std::lock_guard<std::mutex> lock(mutex_);
  FlagOutliersAndCull(camera_, /*landmarks=*/nullptr, &map_);
}

SlamSystem::MapCounts SlamSystem::map_counts() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return {map_.num_keyframes(), map_.num_landmarks()};
}

MapAdjusterStats SlamSystem::mapping_stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return adjuster_->stats();
}

SlamSystem::~SlamSystem() {
  if (mapper_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    queue_changed_.notify_all();
    mapper_.join();
  }
  // The adjuster's threads, if any, go before the map and the mutex they use.
  adjuster_.reset();
}

bool SlamSystem::FinalAdjustment(AdjustmentSummary* summary, std::string* error) {
  return CompleteAdjustment(/*write_back=*/true, /*wait_for_mapping=*/true, summary, error);
}

bool SlamSystem::CheckpointAdjustment(AdjustmentSummary* summary, std::string* error,
                                      bool wait_for_mapping) {
  return CompleteAdjustment(/*write_back=*/false, wait_for_mapping, summary, error);
}

bool SlamSystem::CompleteAdjustment(bool write_back, bool wait_for_mapping,
                                    AdjustmentSummary* summary, std::string* error) {
  if (wait_for_mapping || write_back) WaitForMapping(/*complete_adjustment_next=*/write_back);
  std::unique_lock<std::mutex> lock(mutex_);
  if (!initialised_) {
    *error = "not initialised";
    return false;
  }
  BundleAdjusterOptions options = options_.ba;
  options.solver.max_num_iterations = std::max(options_.full_ba_iterations, 30);
  if (write_back && options_.threaded_mapping) {
    options.solver.num_threads = std::max(options.solver.num_threads, options_.final_ba_threads);
  }
  const auto start = std::chrono::steady_clock::now();
  if (!write_back) {
    // The problem holds its own copies: the mapping threads may go on meanwhile.
    PreparedAdjustment adjustment;
    if (!adjustment.Prepare(options, ProblemSelection(), map_, error)) return false;
    lock.unlock();
    return adjustment.Solve(summary, error);
  }
  const bool ok = Adjust(options, ProblemSelection(), &map_, summary, error);
  ba_ms_.push_back(MillisecondsSince(start));
  return ok;
}

void SlamSystem::ForgetPose() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (initialised_) tracker_.ForgetPose();
}

Relocalisation SlamSystem::PlaceFrame(const std::vector<Corner>& corners,
                                      const CornerDescriptors& descriptors) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!initialised_) return Relocalisation();
  if (place_relocaliser_ == nullptr) {
    RelocaliserOptions options = options_.relocaliser;
    options.project_landmarks =
        true;  // Every landmark at its corner, for pairing with another map.
    place_relocaliser_ = std::make_unique<Relocaliser>(options);
  }
  return place_relocaliser_->Relocalise(frontend_map_, corners, descriptors);
}

bool SlamSystem::Absorb(SlamSystem* newer, const MapJoin& join, bool continue_from_newer,
                        JoinedIds* ids, AdjustmentSummary* summary, std::string* error) {
  CHECK(newer != this && newer->initialised_ && initialised_);
  CHECK(!options_.global_frame) << "only relative-frame maps are joined";
  std::unique_lock<std::mutex> lock(mutex_, std::defer_lock);
  std::unique_lock<std::mutex> newer_lock(newer->mutex_, std::defer_lock);
  std::lock(lock, newer_lock);
  CHECK(queue_.empty() && newer->queue_.empty()) << "Absorb with keyframes waiting to be mapped";
  *ids = AppendJoinedMap(newer->frontend_map_, join, &frontend_map_);
  // Newer's frames in this map: its keyframes' and landmarks' ids here, in this map's scale.
  for (TrackedFrameRecord record : newer->frame_records_) {
    if (record.keyframe != kInvalidKeyframe) record.keyframe = ids->keyframes[record.keyframe];
    record.latest = ids->keyframes[record.latest];
    record.T_camera_latest.t *= join.older_from_newer.scale;
    for (FrameMatch& match : record.matches) match.landmark = ids->landmarks[match.landmark];
    frame_records_.push_back(std::move(record));
  }
  if (continue_from_newer) {
    // The camera where newer's tracker has it, in this map's scale; the motion models at rest.
    Rigid3d T_camera_latest = newer->tracker_.T_camera_latest();
    T_camera_latest.t *= join.older_from_newer.scale;
    tracker_.Start(ids->keyframes[newer->tracker_.latest()], Rigid3d(), T_camera_latest);
  }
  newer_lock.unlock();
  BundleAdjusterOptions options = options_.ba;
  options.solver.max_num_iterations = std::max(options_.full_ba_iterations, 30);
  const auto start = std::chrono::steady_clock::now();
  const bool ok = Adjust(options, ProblemSelection(), &map_, summary, error);
  ba_ms_.push_back(MillisecondsSince(start));
  FlagOutliersAndCull(camera_, /*landmarks=*/nullptr, &map_);
  return ok;
}

TrajectoryRefinement SlamSystem::RefinedTrajectory() const {
  std::lock_guard<std::mutex> lock(mutex_);
  TrajectoryRefinerOptions options;
  options.pose = options_.pose;
  options.min_matches = options_.min_found;
  options.num_threads = options_.finishing_threads;
  return RefineTrajectory(map_, camera_, frame_records_, options);
}

Trajectory SlamSystem::KeyframeTrajectory() const {
  Trajectory out;
  for (KeyframeId k = 0; k < map_.num_keyframes(); ++k) {
    out.push_back({map_.keyframe(k).timestamp, map_.T_root_keyframe(k)});
  }
  return out;
}

}  // namespace rba
