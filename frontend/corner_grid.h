// FAST corners of one pyramid level bucketed into square cells, for the radius queries of the
// patch search (which corners of the current image lie near a landmark's predicted pixel).
#ifndef FRONTEND_CORNER_GRID_H_
#define FRONTEND_CORNER_GRID_H_

#include <Eigen/Core>
#include <vector>

#include "frontend/feature_detector.h"

namespace rba {

class CornerGrid {
 public:
  CornerGrid() = default;
  // corners: all corners of every level (from DetectCorners); keeps those of `level`. Corners
  // outside the image are bucketed into the nearest border cell, so every corner is found.
  CornerGrid(const std::vector<Corner>& corners, int level, int image_width_at_level,
             int image_height_at_level, int cell = 16);

  // Indices (into the constructor's `corners` vector) of corners of this level within `radius`
  // (level pixels, inclusive) of `center` (level pixels), in cell order. Clears `out` first.
  void Query(const Eigen::Vector2f& center, float radius, std::vector<int>* out) const;

  // Calls visit(index, position) for every corner of Query(center, radius), without allocating.
  template <typename Visitor>
  void ForEachInRadius(const Eigen::Vector2f& center, float radius, Visitor&& visit) const;

  int level() const { return level_; }
  int size() const { return static_cast<int>(entries_.size()); }

 private:
  struct Entry {
    float x, y;
    int index;
  };
  int CellX(float x) const;
  int CellY(float y) const;

  int level_ = 0;
  int cell_ = 16;
  float inv_cell_ = 1.0f / 16;
  int cells_x_ = 0;
  int cells_y_ = 0;
  std::vector<int> cell_start_;  // cells_x_ * cells_y_ + 1 offsets into entries_ (row-major).
  std::vector<Entry> entries_;
};

inline int CornerGrid::CellX(float x) const {
  const int c = static_cast<int>(x * inv_cell_);  // Truncation; negatives clamp to 0 below.
  return x < 0 ? 0 : (c >= cells_x_ ? cells_x_ - 1 : c);
}

inline int CornerGrid::CellY(float y) const {
  const int c = static_cast<int>(y * inv_cell_);
  return y < 0 ? 0 : (c >= cells_y_ ? cells_y_ - 1 : c);
}

template <typename Visitor>
void CornerGrid::ForEachInRadius(const Eigen::Vector2f& center, float radius,
                                 Visitor&& visit) const {
  if (entries_.empty() || !(radius >= 0)) return;
  const int x0 = CellX(center.x() - radius), x1 = CellX(center.x() + radius);
  const int y0 = CellY(center.y() - radius), y1 = CellY(center.y() + radius);
  const float r2 = radius * radius;
  for (int cy = y0; cy <= y1; ++cy) {
    const int row = cy * cells_x_;
    const int end = cell_start_[row + x1 + 1];
    for (int i = cell_start_[row + x0]; i < end; ++i) {
      const Entry& e = entries_[i];
      const float dx = e.x - center.x(), dy = e.y - center.y();
      if (dx * dx + dy * dy <= r2) visit(e.index, Eigen::Vector2f(e.x, e.y));
    }
  }
}

}  // namespace rba

#endif  // FRONTEND_CORNER_GRID_H_
