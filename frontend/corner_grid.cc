#include "frontend/corner_grid.h"

#include <glog/logging.h>

#include <algorithm>

namespace rba {

CornerGrid::CornerGrid(const std::vector<Corner>& corners, int level, int image_width_at_level,
                       int image_height_at_level, int cell)
    : level_(level), cell_(cell), inv_cell_(1.0f / cell) {
  CHECK_GT(cell, 0);
  CHECK_GT(image_width_at_level, 0);
  CHECK_GT(image_height_at_level, 0);
  cells_x_ = (image_width_at_level + cell - 1) / cell;
  cells_y_ = (image_height_at_level + cell - 1) / cell;
  // Counting sort by cell: count, prefix sum, scatter.
  const int num_cells = cells_x_ * cells_y_;
  cell_start_.assign(num_cells + 1, 0);
  std::vector<int> cell_of(corners.size(), -1);
  int count = 0;
  for (size_t i = 0; i < corners.size(); ++i) {
    if (corners[i].level != level) continue;
    const Eigen::Vector2f& p = corners[i].position;
    cell_of[i] = CellY(p.y()) * cells_x_ + CellX(p.x());
    ++cell_start_[cell_of[i] + 1];
    ++count;
  }
  for (int c = 0; c < num_cells; ++c) cell_start_[c + 1] += cell_start_[c];
  entries_.resize(count);
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (size_t i = 0; i < corners.size(); ++i) {
    if (cell_of[i] < 0) continue;
    entries_[fill[cell_of[i]]++] = {corners[i].position.x(), corners[i].position.y(),
                                    static_cast<int>(i)};
  }
}

void CornerGrid::Query(const Eigen::Vector2f& center, float radius, std::vector<int>* out) const {
  out->clear();
  ForEachInRadius(center, radius,
                  [out](int index, const Eigen::Vector2f&) { out->push_back(index); });
}

}  // namespace rba
