#include "split_map/scism_adjuster.h"

namespace rba {
namespace {

ScismMapperOptions WithThreads(ScismMapperOptions options, const std::mutex* map_mutex) {
  options.threaded = map_mutex != nullptr;
  return options;
}

}  // namespace

ScismMapAdjuster::ScismMapAdjuster(Map* map, std::mutex* map_mutex,
                                   const ScismMapperOptions& options)
    : mapper_(map, map_mutex, WithThreads(options, map_mutex)) {}

MapAdjusterStats ScismMapAdjuster::stats() const {
  const ScismStats& scism = mapper_.stats();
  MapAdjusterStats stats;
  stats.mapping = "scism";
  stats.local_ms = scism.local_ms;
  stats.local_map_keyframes = scism.local_map_keyframes;
  stats.local_problem_keyframes = scism.local_problem_keyframes;
  stats.local_problem_residuals = scism.local_problem_residuals;
  stats.local_cpu_ms = scism.local_cpu_ms;
  stats.local_iterations = scism.local_iterations;
  stats.bulk_ms = scism.bulk_ms;
  stats.limbo_count = scism.limbo_count;
  stats.excluded_measurements = scism.excluded_measurements;
  stats.stopped = scism.bulk_stopped + scism.local_stopped;
  return stats;
}

}  // namespace rba
