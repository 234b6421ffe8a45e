#include "toile/core/heightfield.h"

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <cmath>

namespace toile {

Image<float> NormalsFromHeights(ConstImageView<float> heights, double pitch_mm) {
  const int w = heights.width(), h = heights.height();
  Image<float> normals(w, h, 3);
  // The 8 neighbours in counter-clockwise order (x right, y up the rows).
  static constexpr int kDx[8] = {1, 1, 0, -1, -1, -1, 0, 1};
  static constexpr int kDy[8] = {0, 1, 1, 1, 0, -1, -1, -1};
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      float* out = normals.view().pixel(x, y);
      const float hc = heights(x, y);
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      if (std::isfinite(hc)) {
        Eigen::Vector3d edge[8];
        bool present[8];
        for (int k = 0; k < 8; ++k) {
          const int nx = x + kDx[k], ny = y + kDy[k];
          present[k] = nx >= 0 && ny >= 0 && nx < w && ny < h && std::isfinite(heights(nx, ny));
          if (present[k])
            edge[k] = {kDx[k] * pitch_mm, kDy[k] * pitch_mm, double(heights(nx, ny)) - hc};
        }
        for (int k = 0; k < 8; ++k) {
          const int k1 = (k + 1) % 8;
          if (present[k] && present[k1]) sum += edge[k].cross(edge[k1]);
        }
      }
      const double norm = sum.norm();
      if (norm > 0) {
        out[0] = static_cast<float>(sum.x() / norm);
        out[1] = static_cast<float>(sum.y() / norm);
        out[2] = static_cast<float>(sum.z() / norm);
      } else {
        out[0] = 0;
        out[1] = 0;
        out[2] = 1;
      }
    }
  });
  return normals;
}

}  // namespace toile
