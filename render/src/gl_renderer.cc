#include "gl_renderer.h"

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <chrono>
#include <vector>

#include "gl_shaders.h"
#include "shading.h"

namespace toile::render::detail {
namespace {

std::unexpected<Error> GlError(std::string_view what) {
  return std::unexpected(Error(ErrorCode::kUnsupported, fmt::format("OpenGL: {}", what)));
}

Result<GLuint> CompileShader(GLenum type, const char* source) {
  const GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = 0;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[4096];
    glGetShaderInfoLog(shader, sizeof log, nullptr, log);
    glDeleteShader(shader);
    return MakeError(ErrorCode::kInternal, "OpenGL: the {} shader does not compile: {}",
                     type == GL_VERTEX_SHADER ? "vertex" : "fragment", log);
  }
  return shader;
}

// Per instance: lo (3), hi (3), alpha.
struct Instance {
  float lo[3], hi[3], alpha;
};

Instance MakeInstance(const Aabb& box, float alpha) {
  return {{box.lo.x(), box.lo.y(), box.lo.z()}, {box.hi.x(), box.hi.y(), box.hi.z()}, alpha};
}

// The unit cube's 12 triangles, counter-clockwise seen from outside.
std::vector<float> UnitCube() {
  const int faces[6][4][3] = {
      {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}},  // +z
      {{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}},  // -z
      {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {1, 0, 1}},  // +x
      {{0, 0, 0}, {0, 0, 1}, {0, 1, 1}, {0, 1, 0}},  // -x
      {{0, 1, 0}, {0, 1, 1}, {1, 1, 1}, {1, 1, 0}},  // +y
      {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}},  // -y
  };
  std::vector<float> v;
  for (const auto& f : faces)
    for (int k : {0, 1, 2, 0, 2, 3})
      for (int a = 0; a < 3; ++a) v.push_back(float(f[k][a]));
  return v;
}

void SetInstanceAttributes(GLuint vbo) {
  glBindBuffer(GL_ARRAY_BUFFER, vbo);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(Instance),
                        reinterpret_cast<void*>(offsetof(Instance, lo)));
  glVertexAttribDivisor(1, 1);
  glEnableVertexAttribArray(2);
  glVertexAttribPointer(2, 3, GL_FLOAT, GL_FALSE, sizeof(Instance),
                        reinterpret_cast<void*>(offsetof(Instance, hi)));
  glVertexAttribDivisor(2, 1);
  glEnableVertexAttribArray(3);
  glVertexAttribPointer(3, 1, GL_FLOAT, GL_FALSE, sizeof(Instance),
                        reinterpret_cast<void*>(offsetof(Instance, alpha)));
  glVertexAttribDivisor(3, 1);
}

// The program of one kind of draw (KIND in the shaders): the plane, the boxes or the mesh.
Result<GLuint> LinkProgram(int kind) {
  auto specialise = [&](const char* source) {
    std::string text(source);
    const size_t line = text.find('\n') + 1;
    return text.insert(line, fmt::format("#define KIND {}\n", kind));
  };
  const std::string vertex = specialise(kVertexShader), fragment = specialise(kFragmentShader);
  TOILE_ASSIGN_OR_RETURN(GLuint vs, CompileShader(GL_VERTEX_SHADER, vertex.c_str()));
  TOILE_ASSIGN_OR_RETURN(GLuint fs, CompileShader(GL_FRAGMENT_SHADER, fragment.c_str()));
  const GLuint program = glCreateProgram();
  glAttachShader(program, vs);
  glAttachShader(program, fs);
  glLinkProgram(program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096];
    glGetProgramInfoLog(program, sizeof log, nullptr, log);
    glDeleteProgram(program);
    return MakeError(ErrorCode::kInternal, "OpenGL: the shaders (kind {}) do not link: {}", kind,
                     log);
  }
  return program;
}

// One of the copy's maps as a half-float RGBA texture, filtered linearly and clamped; four
// channels each because llvmpipe filters RGBA far faster than RGB. `rgba` is scratch space of
// the map's size.
void UploadTexture(GLuint texture, const Image<float>& image, std::vector<float>& rgba) {
  glBindTexture(GL_TEXTURE_2D, texture);
  const int channels = image.channels();
  for (size_t p = 0; p < size_t(image.width()) * image.height(); ++p)
    for (int c = 0; c < 4; ++c)
      rgba[4 * p + size_t(c)] = c < channels ? image.data()[p * size_t(channels) + size_t(c)] : 0.f;
  glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA16F, image.width(), image.height(), 0, GL_RGBA, GL_FLOAT,
               rgba.data());
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

}  // namespace

Result<std::unique_ptr<GlRenderer>> GlRenderer::Create(std::shared_ptr<const DigitalCopy> copy,
                                                       std::unique_ptr<EglContext> context) {
  std::unique_ptr<GlRenderer> r(new GlRenderer);
  r->copy_ = std::move(copy);
  r->floors_ = BoxFloors(*r->copy_);
  r->context_ = std::move(context);
  TOILE_RETURN_IF_ERROR(r->context_->MakeCurrent());
  TOILE_RETURN_IF_ERROR(r->Init());
  return r;
}

GlRenderer::~GlRenderer() {
  if (!context_ || !context_->MakeCurrent()) return;
  for (GLuint program : programs_) glDeleteProgram(program);
  glDeleteTextures(4, textures_);
  const GLuint buffers[] = {cube_vbo_,  quad_vbo_, instance_vbo_,
                            plane_vbo_, mesh_ibo_, relief_vbo_};
  glDeleteBuffers(6, buffers);
  const GLuint arrays[] = {cube_vao_, quad_vao_, mesh_vao_};
  glDeleteVertexArrays(3, arrays);
  glDeleteFramebuffers(1, &fbo_);
  const GLuint rbs[] = {colour_rb_, depth_rb_};
  glDeleteRenderbuffers(2, rbs);
}

std::string GlRenderer::Name() const { return "gl: " + context_->renderer(); }

Status GlRenderer::Init() {
  for (int kind = 0; kind < 3; ++kind) {
    TOILE_ASSIGN_OR_RETURN(programs_[kind], LinkProgram(kind));
  }
  const auto& m = copy_->manifest;
  glGenTextures(4, textures_);
  const Image<float>* images[4] = {&copy_->geometry, &copy_->rho_d, &copy_->rho_s, &copy_->lobe};
  std::vector<float> rgba(size_t(m.width) * m.height * 4);
  for (int t = 0; t < 4; ++t) UploadTexture(textures_[t], *images[t], rgba);
  // The unit cube (boxes, relief) and the unit quad (the plane), with instance buffers.
  const std::vector<float> cube = UnitCube();
  const std::vector<float> quad = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 1, 0};
  glGenVertexArrays(1, &cube_vao_);
  glGenVertexArrays(1, &quad_vao_);
  glGenVertexArrays(1, &mesh_vao_);
  GLuint buffers[6];
  glGenBuffers(6, buffers);
  cube_vbo_ = buffers[0];
  quad_vbo_ = buffers[1];
  instance_vbo_ = buffers[2];
  plane_vbo_ = buffers[3];
  mesh_ibo_ = buffers[4];
  relief_vbo_ = buffers[5];
  auto unit = [](GLuint vao, GLuint vbo, const std::vector<float>& corners) {
    glBindVertexArray(vao);
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(corners.size() * sizeof(float)), corners.data(),
                 GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  };
  unit(cube_vao_, cube_vbo_, cube);
  unit(quad_vao_, quad_vbo_, quad);
  glBindVertexArray(quad_vao_);
  // The plane's area depends on the camera: filled in by Draw.
  glBindBuffer(GL_ARRAY_BUFFER, plane_vbo_);
  glBufferData(GL_ARRAY_BUFFER, sizeof(Instance), nullptr, GL_DYNAMIC_DRAW);
  SetInstanceAttributes(plane_vbo_);
  const Instance relief = MakeInstance(WholeVolume(*copy_), 1.f);
  glBindBuffer(GL_ARRAY_BUFFER, relief_vbo_);
  glBufferData(GL_ARRAY_BUFFER, sizeof relief, &relief, GL_STATIC_DRAW);
  // The mesh: vertices from gl_VertexID and the height texture.
  const std::vector<uint32_t> indices = processing::GridTriangles(m.width, m.height);
  mesh_indices_ = indices.size();
  glBindVertexArray(mesh_vao_);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, mesh_ibo_);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(indices.size() * 4), indices.data(),
               GL_STATIC_DRAW);
  glBindVertexArray(0);
  if (const GLenum e = glGetError(); e != GL_NO_ERROR)
    return GlError(fmt::format("uploading the copy failed (error 0x{:04x})", e));
  return Ok();
}

Status GlRenderer::EnsureFramebuffer(int width, int height) {
  if (fbo_ && width == fb_width_ && height == fb_height_) return Ok();
  if (!fbo_) {
    glGenFramebuffers(1, &fbo_);
    glGenRenderbuffers(1, &colour_rb_);
    glGenRenderbuffers(1, &depth_rb_);
  }
  // Half floats: linear colour to 65504 with 11 bits of mantissa, far beyond an 8-bit picture's
  // needs, at half the bandwidth of RGBA32F (llvmpipe's far/front frame 3.3 -> 2.5 ms).
  glBindRenderbuffer(GL_RENDERBUFFER, colour_rb_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA16F, width, height);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_rb_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_rb_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_rb_);
  if (const GLenum s = glCheckFramebufferStatus(GL_FRAMEBUFFER); s != GL_FRAMEBUFFER_COMPLETE)
    return GlError(fmt::format("the {} x {} half-float framebuffer is incomplete (0x{:04x})", width,
                               height, s));
  fb_width_ = width;
  fb_height_ = height;
  return Ok();
}

Result<std::pair<size_t, size_t>> GlRenderer::Draw(const Camera& camera, const Light& light,
                                                   const RenderOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_RETURN_IF_ERROR(context_->MakeCurrent());
  const int ss = options.supersampling, width = camera.width * ss, height = camera.height * ss;
  TOILE_RETURN_IF_ERROR(EnsureFramebuffer(width, height));
  const auto& m = copy_->manifest;
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, width, height);
  glClearColor(0, 0, 0, 0);
  glClearDepth(1);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glEnable(GL_CULL_FACE);
  glCullFace(GL_BACK);
  glEnable(GL_BLEND);
  // Colour blended by the fragment's alpha, alpha accumulated into coverage.
  glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
  const Eigen::Matrix4f clip_from_world =
      (camera.ClipFromView() * camera.ViewFromWorld()).cast<float>();
  const Eigen::Vector3f eye = camera.eye.cast<float>(),
                        l = light.Direction().normalized().cast<float>();
  for (int t = 0; t < 4; ++t) {
    glActiveTexture(GLenum(GL_TEXTURE0 + t));
    glBindTexture(GL_TEXTURE_2D, textures_[t]);
  }
  // 0 the plane, 1 the mesh, 2 the boxes.
  auto use = [&](int kind) {
    const GLuint program = programs_[kind];
    glUseProgram(program);
    auto loc = [&](const char* name) { return glGetUniformLocation(program, name); };
    glUniformMatrix4fv(loc("u_clip_from_world"), 1, GL_FALSE, clip_from_world.data());
    glUniform2i(loc("u_grid"), m.width, m.height);
    glUniform1f(loc("u_pitch"), float(m.pitch_mm));
    glUniform3fv(loc("u_eye"), 1, eye.data());
    glUniform3fv(loc("u_light"), 1, l.data());
    glUniform1f(loc("u_step_texels"), float(options.step_texels));
    glUniform1i(loc("u_min_steps"), options.min_linear_steps);
    glUniform1i(loc("u_max_steps"), options.max_linear_steps);
    glUniform1i(loc("u_binary_steps"), options.binary_steps);
    glUniform1i(loc("u_show_boxes"), options.show_boxes ? 1 : 0);
    glUniform1i(loc("u_parallax_iterations"), options.parallax_iterations);
    const char* samplers[4] = {"u_geometry", "u_rho_d", "u_rho_s", "u_lobe"};
    for (int t = 0; t < 4; ++t) glUniform1i(loc(samplers[t]), t);
  };
  size_t drawn = 0, opaque = 0;
  switch (options.mode) {
    case RenderMode::kMesh:
      use(1);
      glDisable(GL_CULL_FACE);  // a heightfield seen from above; a steep facet may face away
      glBindVertexArray(mesh_vao_);
      glDrawElements(GL_TRIANGLES, GLsizei(mesh_indices_), GL_UNSIGNED_INT, nullptr);
      break;
    case RenderMode::kRelief:
      use(2);
      glBindVertexArray(cube_vao_);
      SetInstanceAttributes(relief_vbo_);
      glDrawArraysInstanced(GL_TRIANGLES, 0, 36, 1);
      break;
    case RenderMode::kBump:
    case RenderMode::kHybrid:
    case RenderMode::kAdaptive: {
      // The boxes first, depth-tested, each blended over the last (colour by alpha, coverage
      // accumulated); then the plane under what they leave uncovered, without depth test.
      if (options.mode != RenderMode::kBump) {
        const std::vector<float> alphas = BoxAlphas(*copy_, camera, options.mode, options.blend);
        std::vector<Instance> instances;
        for (size_t b = 0; b < alphas.size(); ++b) {
          if (!(alphas[b] > 0)) continue;
          instances.push_back(
              MakeInstance(BoxVolume(*copy_, copy_->boxes[b], floors_[b]), alphas[b]));
          opaque += alphas[b] >= 1;
        }
        drawn = instances.size();
        if (!instances.empty()) {
          use(2);
          glBindVertexArray(cube_vao_);
          glBindBuffer(GL_ARRAY_BUFFER, instance_vbo_);
          glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(instances.size() * sizeof(Instance)),
                       instances.data(), GL_STREAM_DRAW);
          SetInstanceAttributes(instance_vbo_);
          glDrawArraysInstanced(GL_TRIANGLES, 0, 36, GLsizei(instances.size()));
        }
      }
      use(0);
      const Instance plane = MakeInstance(PlaneArea(*copy_, eye), 1.f);
      glBindBuffer(GL_ARRAY_BUFFER, plane_vbo_);
      glBufferSubData(GL_ARRAY_BUFFER, 0, sizeof plane, &plane);
      glDisable(GL_DEPTH_TEST);
      glDisable(GL_CULL_FACE);
      glBlendFuncSeparate(GL_ONE_MINUS_DST_ALPHA, GL_ONE, GL_ONE_MINUS_DST_ALPHA, GL_ONE);
      glBindVertexArray(quad_vao_);
      glDrawArraysInstanced(GL_TRIANGLES, 0, 6, 1);
      break;
    }
  }
  glBindVertexArray(0);
  if (const GLenum e = glGetError(); e != GL_NO_ERROR)
    return GlError(fmt::format("drawing failed (error 0x{:04x})", e));
  return std::pair{drawn, opaque};
}

Result<Frame> GlRenderer::Render(const Camera& camera, const Light& light,
                                 const RenderOptions& options) {
  TOILE_ASSIGN_OR_RETURN(auto counts, Draw(camera, light, options));
  Frame frame;
  frame.boxes_drawn = counts.first;
  frame.boxes_opaque = counts.second;
  const int ss = options.supersampling, width = camera.width * ss, height = camera.height * ss;
  std::vector<float> rgba(size_t(width) * height * 4);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glReadPixels(0, 0, width, height, GL_RGBA, GL_FLOAT, rgba.data());
  frame.rgb = Image<float>(camera.width, camera.height, 3, 0.f);
  frame.coverage = Image<uint8_t>(camera.width, camera.height, 1, uint8_t(0));
  const float weight = 1.f / float(ss * ss);
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x)
      for (int sy = 0; sy < ss; ++sy)
        for (int sx = 0; sx < ss; ++sx) {
          // GL rows run up.
          const float* p =
              &rgba[4 * (size_t(height - 1 - (y * ss + sy)) * width + size_t(x * ss + sx))];
          if (!(p[3] > 0)) continue;
          frame.coverage(x, y) = 255;
          for (int c = 0; c < 3; ++c) frame.rgb(x, y, c) += p[c] * weight;
        }
  return frame;
}

Result<double> GlRenderer::TimeFrames(const Camera& camera, const Light& light,
                                      const RenderOptions& options, int frames) {
  TOILE_RETURN_IF_ERROR(Draw(camera, light, options));  // warm: shaders specialised, buffers sized
  glFinish();
  const auto start = std::chrono::steady_clock::now();
  for (int f = 0; f < frames; ++f) TOILE_RETURN_IF_ERROR(Draw(camera, light, options));
  glFinish();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() /
         std::max(frames, 1);
}

Status GlRenderer::Present(int window_width, int window_height) {
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
  glViewport(0, 0, window_width, window_height);
  glClearColor(0.1f, 0.1f, 0.1f, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glEnable(GL_FRAMEBUFFER_SRGB);
  glBlitFramebuffer(0, 0, fb_width_, fb_height_, 0, 0, window_width, window_height,
                    GL_COLOR_BUFFER_BIT, GL_LINEAR);
  glDisable(GL_FRAMEBUFFER_SRGB);
  return context_->SwapBuffers();
}

}  // namespace toile::render::detail

namespace toile::render {

Result<std::unique_ptr<Renderer>> MakeGlRenderer(std::shared_ptr<const DigitalCopy> copy) {
  if (!copy) return MakeError(ErrorCode::kInvalidArgument, "no copy to render");
  TOILE_RETURN_IF_ERROR(processing::ValidateCopy(*copy));
  TOILE_ASSIGN_OR_RETURN(auto context, detail::EglContext::Surfaceless());
  TOILE_ASSIGN_OR_RETURN(auto renderer,
                         detail::GlRenderer::Create(std::move(copy), std::move(context)));
  return std::unique_ptr<Renderer>(std::move(renderer));
}

}  // namespace toile::render
