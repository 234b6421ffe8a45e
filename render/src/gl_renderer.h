// The OpenGL backend (internal): the viewer draws with it on its window's context.
#pragma once

#include <memory>
#include <vector>

#include "egl_context.h"
#include "toile/render/renderer.h"

namespace toile::render::detail {

class GlRenderer final : public Renderer {
 public:
  // Uploads the copy on `context` (made current); the renderer keeps the context alive.
  static Result<std::unique_ptr<GlRenderer>> Create(std::shared_ptr<const DigitalCopy> copy,
                                                    std::unique_ptr<EglContext> context);
  ~GlRenderer() override;

  std::string Name() const override;
  Result<Frame> Render(const Camera& camera, const Light& light,
                       const RenderOptions& options) override;
  Result<double> TimeFrames(const Camera& camera, const Light& light, const RenderOptions& options,
                            int frames) override;

  // Draws into the offscreen framebuffer; returns the boxes drawn and opaque.
  Result<std::pair<size_t, size_t>> Draw(const Camera& camera, const Light& light,
                                         const RenderOptions& options);
  // Copies the last frame to the window (the default framebuffer) and swaps.
  Status Present(int window_width, int window_height);

 private:
  GlRenderer() = default;
  Status Init();
  Status EnsureFramebuffer(int width, int height);

  std::shared_ptr<const DigitalCopy> copy_;
  std::unique_ptr<EglContext> context_;
  std::vector<float> floors_;                                      // each box's lowest height
  unsigned programs_[3] = {0, 0, 0}, textures_[4] = {0, 0, 0, 0};  // programs: plane, mesh, box
  unsigned cube_vao_ = 0, cube_vbo_ = 0, quad_vao_ = 0, quad_vbo_ = 0, instance_vbo_ = 0,
           plane_vbo_ = 0;
  unsigned mesh_vao_ = 0, mesh_ibo_ = 0, relief_vbo_ = 0;
  size_t mesh_indices_ = 0;
  unsigned fbo_ = 0, colour_rb_ = 0, depth_rb_ = 0;
  int fb_width_ = 0, fb_height_ = 0;
};

}  // namespace toile::render::detail
