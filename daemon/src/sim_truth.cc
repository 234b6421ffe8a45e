#include "toile/daemon/sim_truth.h"

namespace toile::daemon {

TrueGeometry TrueGeometryOf(const sim::CaptureRenderer& renderer) {
  const sim::Painting& p = renderer.painting();
  TrueGeometry out;
  processing::Heightfield& hf = out.heightfield;
  hf.pitch_mm = p.pitch_mm;
  hf.canvas_from_camera = renderer.rig_from_canvas().Inverse() * renderer.rig_from_camera();
  hf.height = Image<float>(p.canvas_width, p.canvas_height, 1);
  hf.valid = Image<uint8_t>(p.canvas_width, p.canvas_height, 1, uint8_t(255));
  hf.normal = Image<float>(p.canvas_width, p.canvas_height, 3);
  for (int j = 0; j < p.canvas_height; ++j)
    for (int i = 0; i < p.canvas_width; ++i) {
      hf.height(i, j) = p.height_mm(p.canvas_x0 + i, p.canvas_y0 + j);
      for (int c = 0; c < 3; ++c)
        hf.normal(i, j, c) = p.normal(p.canvas_x0 + i, p.canvas_y0 + j, c);
    }
  hf.max_height_mm = p.canvas_max_height_mm;
  processing::Heightfield& s = out.surroundings;
  s.pitch_mm = p.pitch_mm;
  s.origin_u_mm = p.X(0);
  s.origin_v_mm = p.Y(0);
  s.canvas_from_camera = hf.canvas_from_camera;
  s.height = p.height_mm.Clone();
  s.valid = Image<uint8_t>(p.width(), p.height(), 1, uint8_t(255));
  s.normal = p.normal.Clone();
  return out;
}

}  // namespace toile::daemon
