#include "display/display_projector.h"

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <atomic>
#include <vector>

#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::drivers {
namespace {

constexpr auto kOpenTimeout = std::chrono::seconds(10);

// GLFW is one per process: one display projector at a time.
std::atomic<bool> g_open{false};
std::atomic<bool>* g_lost = nullptr;

const char* kVertex = R"(#version 330 core
void main() {
  vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
})";
// One pattern pixel per screen pixel, row 0 at the top; no filtering, no colour conversion.
const char* kFragment = R"(#version 330 core
uniform sampler2D pattern;
out vec4 colour;
void main() {
  ivec2 size = textureSize(pattern, 0);
  ivec2 p = ivec2(gl_FragCoord.xy);
  float v = texelFetch(pattern, ivec2(p.x, size.y - 1 - p.y), 0).r;
  colour = vec4(v, v, v, 1.0);
})";

std::string GlfwError() {
  const char* description = nullptr;
  glfwGetError(&description);
  return description ? description : "no details";
}

GLuint Compile(GLenum type, const char* source, std::string& log) {
  GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = 0;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char text[1024] = {};
    glGetShaderInfoLog(shader, sizeof text, nullptr, text);
    log = text;
  }
  return shader;
}

GLuint Texture(const Image<uint8_t>& image) {
  GLuint texture = 0;
  glGenTextures(1, &texture);
  glBindTexture(GL_TEXTURE_2D, texture);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, image.view().row_stride());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, image.width(), image.height(), 0, GL_RED, GL_UNSIGNED_BYTE,
               image.data());
  glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  return texture;
}

}  // namespace

struct DisplayProjector::Window {
  GLFWwindow* window = nullptr;
  GLuint program = 0, vao = 0, scratch = 0;
  std::vector<GLuint> textures;
  std::atomic<bool> lost{false};

  void DeleteTextures() {
    if (!textures.empty()) glDeleteTextures(static_cast<GLsizei>(textures.size()), textures.data());
    textures.clear();
  }
  void Close() {
    if (!window) return;
    DeleteTextures();
    if (scratch) glDeleteTextures(1, &scratch);
    scratch = 0;
    if (program) glDeleteProgram(program);
    if (vao) glDeleteVertexArrays(1, &vao);
    program = vao = 0;
    glfwDestroyWindow(window);
    window = nullptr;
  }
};

Status DisplayProjectorOptions::Validate() const {
  return Check()
      .That(driver.empty() || driver == "display", "driver", "must be display")
      .NonNegative("width", width)
      .NonNegative("height", height)
      .That((width == 0) == (height == 0), "width", "needs a height too (or neither)")
      .InRange("settle_frames", settle_frames, 0, 10)
      .Done();
}

Result<DisplayProjectorOptions> ReadDisplayProjectorOptions(const ConfigNode& section) {
  return ReadConfig<DisplayProjectorOptions>(section);
}

DisplayProjector::DisplayProjector(DisplayProjectorOptions options)
    : options_(std::move(options)), window_(std::make_unique<Window>()) {
  identity_.driver = "display";
  identity_.model = options_.monitor.empty() ? "full-screen window" : options_.monitor;
  if (const char* display = std::getenv("DISPLAY")) identity_.address = display;
}

std::string DisplayProjector::Describe() const { return identity_.Describe("projector"); }

Result<std::unique_ptr<DisplayProjector>> DisplayProjector::Open(DisplayProjectorOptions options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (g_open.exchange(true)) {
    return MakeError(ErrorCode::kBusy, "display projector: one is already open in this process");
  }
  std::unique_ptr<DisplayProjector> projector(new DisplayProjector(std::move(options)));
  projector->thread_ = std::jthread([p = projector.get()](std::stop_token stop) { p->Loop(stop); });
  TOILE_RETURN_IF_ERROR(projector->Run([p = projector.get()] { return p->OpenWindow(); },
                                       std::chrono::duration_cast<Milliseconds>(kOpenTimeout),
                                       "opening the window"));
  return projector;
}

DisplayProjector::~DisplayProjector() {
  if (thread_.joinable()) {
    thread_.request_stop();
    wake_.notify_all();
    thread_.join();
  }
  g_open = false;
}

void DisplayProjector::Loop(std::stop_token stop) {
  while (!stop.stop_requested()) {
    std::packaged_task<Status()> task;
    {
      std::unique_lock lock(mutex_);
      wake_.wait_for(lock, std::chrono::milliseconds(50),
                     [&] { return stop.stop_requested() || !tasks_.empty(); });
      if (!tasks_.empty()) {
        task = std::move(tasks_.front());
        tasks_.pop_front();
      }
    }
    if (task.valid()) task();
    if (window_->window) {
      glfwPollEvents();
      if (glfwWindowShouldClose(window_->window)) window_->lost = true;
    }
  }
  if (window_->window) window_->Close();
  g_lost = nullptr;
  glfwTerminate();
}

Status DisplayProjector::Run(std::function<Status()> task, Milliseconds timeout,
                             std::string_view what) {
  std::packaged_task<Status()> packaged(std::move(task));
  std::future<Status> done = packaged.get_future();
  {
    std::lock_guard lock(mutex_);
    tasks_.push_back(std::move(packaged));
  }
  wake_.notify_all();
  if (done.wait_for(timeout) != std::future_status::ready) {
    return std::unexpected(TimeoutError(Describe(), what, timeout));
  }
  return done.get();
}

Status DisplayProjector::OpenWindow() {
  glfwSetErrorCallback([](int code, const char* text) {
    Logger("drivers.display")->debug("GLFW error {:#x}: {}", code, text);
  });
  if (!glfwInit()) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: no display to show patterns on ({}); check DISPLAY and that the "
                     "projector is connected and on",
                     Describe(), GlfwError());
  }
  int count = 0;
  GLFWmonitor** monitors = glfwGetMonitors(&count);
  GLFWmonitor* monitor = nullptr;
  std::string names;
  for (int i = 0; i < count; ++i) {
    const std::string name = glfwGetMonitorName(monitors[i]) ? glfwGetMonitorName(monitors[i]) : "";
    names += (names.empty() ? "" : ", ") + name;
    if (name == options_.monitor) monitor = monitors[i];
  }
  if (options_.monitor.empty() && count == 1) monitor = monitors[0];
  if (!monitor) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: no monitor '{}' (connected: {}); name one with `monitor:` (xrandr "
                     "lists them) and check that the projector is on",
                     Describe(), options_.monitor, names.empty() ? "none" : names);
  }
  const GLFWvidmode* mode = glfwGetVideoMode(monitor);
  if (options_.width > 0 && (mode->width != options_.width || mode->height != options_.height)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}: the monitor runs at {}x{}, the config expects {}x{}; set the "
                     "projector's native mode (xrandr --output ... --mode ...)",
                     Describe(), mode->width, mode->height, options_.width, options_.height);
  }
  identity_.model = glfwGetMonitorName(monitor) ? glfwGetMonitorName(monitor) : identity_.model;
  glfwDefaultWindowHints();
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_AUTO_ICONIFY, GLFW_FALSE);
  glfwWindowHint(GLFW_DECORATED, GLFW_FALSE);
  glfwWindowHint(GLFW_SRGB_CAPABLE, GLFW_FALSE);
  glfwWindowHint(GLFW_REFRESH_RATE, mode->refreshRate);
  window_->window =
      glfwCreateWindow(mode->width, mode->height, "toile projector", monitor, nullptr);
  if (!window_->window) {
    return MakeError(ErrorCode::kDevice, "{}: cannot open a full-screen OpenGL 3.3 window: {}",
                     Describe(), GlfwError());
  }
  glfwMakeContextCurrent(window_->window);
  glfwSwapInterval(1);
  glfwSetInputMode(window_->window, GLFW_CURSOR, GLFW_CURSOR_HIDDEN);
  g_lost = &window_->lost;
  glfwSetMonitorCallback([](GLFWmonitor*, int event) {
    if (event == GLFW_DISCONNECTED && g_lost) *g_lost = true;
  });
  std::string log;
  GLuint vs = Compile(GL_VERTEX_SHADER, kVertex, log),
         fs = Compile(GL_FRAGMENT_SHADER, kFragment, log);
  if (!log.empty()) return MakeError(ErrorCode::kInternal, "{}: shader: {}", Describe(), log);
  window_->program = glCreateProgram();
  glAttachShader(window_->program, vs);
  glAttachShader(window_->program, fs);
  glLinkProgram(window_->program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  glGenVertexArrays(1, &window_->vao);
  int width = 0, height = 0;
  glfwGetFramebufferSize(window_->window, &width, &height);
  capabilities_ = {width, height, 0, {TriggerMode::kFreeRun, TriggerMode::kSoftware}};
  window_->lost = false;
  Logger("drivers.display")
      ->info("{}: {}x{} at {} Hz", Describe(), width, height, mode->refreshRate);
  return Ok();
}

Status DisplayProjector::Draw(int texture) {
  if (!window_->window || window_->lost) {
    return MakeError(ErrorCode::kDisconnected, "{}: the monitor is gone; reconnect it", Describe());
  }
  glViewport(0, 0, capabilities_.width, capabilities_.height);
  // Both buffers get the frame: the second swap returns at the vertical blank after the first.
  for (int i = 0; i <= options_.settle_frames; ++i) {
    if (texture) {
      glUseProgram(window_->program);
      glActiveTexture(GL_TEXTURE0);
      glBindTexture(GL_TEXTURE_2D, static_cast<GLuint>(texture));
      glUniform1i(glGetUniformLocation(window_->program, "pattern"), 0);
      glBindVertexArray(window_->vao);
      glDrawArrays(GL_TRIANGLES, 0, 3);
    } else {
      glClear(GL_COLOR_BUFFER_BIT);
    }
    glfwSwapBuffers(window_->window);
  }
  glFinish();
  std::lock_guard lock(mutex_);
  ++frames_;
  return Ok();
}

DeviceIdentity DisplayProjector::Identity() const {
  std::lock_guard lock(mutex_);
  return identity_;
}

ProjectorCapabilities DisplayProjector::Capabilities() const {
  std::lock_guard lock(mutex_);
  return capabilities_;
}

Status DisplayProjector::Prepare(const PatternSequence& sequence, Milliseconds timeout) {
  TOILE_RETURN_IF_ERROR(ValidateSequence(Capabilities(), sequence));
  // Tasks outlive a timed-out wait: they own what they use.
  auto copy = std::make_shared<PatternSequence>(PatternSequence{sequence.id, {}});
  for (const auto& p : sequence.patterns) copy->patterns.push_back(p.Clone());
  TOILE_RETURN_IF_ERROR(Run(
      [this, copy] {
        window_->DeleteTextures();
        for (const auto& p : copy->patterns) window_->textures.push_back(Texture(p));
        return Ok();
      },
      timeout, "uploading the patterns"));
  std::lock_guard lock(mutex_);
  sequence_ = std::move(*copy);
  showing_.reset();
  return Ok();
}

Status DisplayProjector::Show(int index, Milliseconds timeout, std::stop_token stop) {
  if (stop.stop_requested()) return std::unexpected(CancelledError(Describe(), "show"));
  {
    std::lock_guard lock(mutex_);
    if (index < 0 || index >= static_cast<int>(sequence_.patterns.size())) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{}: pattern {} is not in the prepared sequence '{}' of {}", Describe(),
                       index, sequence_.id, sequence_.patterns.size());
    }
  }
  TOILE_RETURN_IF_ERROR(
      Run([this, index] { return Draw(static_cast<int>(window_->textures[index])); }, timeout,
          fmt::format("showing pattern {}", index)));
  std::lock_guard lock(mutex_);
  showing_ = index;
  return Ok();
}

Status DisplayProjector::ShowSolid(uint8_t level, Milliseconds timeout) {
  TOILE_RETURN_IF_ERROR(Run(
      [this, level] {
        const float v = level / 255.0f;
        glClearColor(v, v, v, 1);
        return Draw(0);
      },
      timeout, "showing a solid level"));
  std::lock_guard lock(mutex_);
  showing_.reset();
  return Ok();
}

Status DisplayProjector::ShowImage(const Image<uint8_t>& image, Milliseconds timeout) {
  const ProjectorCapabilities caps = Capabilities();
  if (image.width() != caps.width || image.height() != caps.height || image.channels() != 1) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: an image of {}x{}x{} on a {}x{} projector",
                     Describe(), image.width(), image.height(), image.channels(), caps.width,
                     caps.height);
  }
  auto copy = std::make_shared<Image<uint8_t>>(image.Clone());
  TOILE_RETURN_IF_ERROR(Run(
      [this, copy] {
        if (window_->scratch) glDeleteTextures(1, &window_->scratch);
        window_->scratch = Texture(*copy);
        return Draw(static_cast<int>(window_->scratch));
      },
      timeout, "showing an image"));
  std::lock_guard lock(mutex_);
  showing_.reset();
  return Ok();
}

Status DisplayProjector::SetTriggerOutput(TriggerMode mode) {
  if (mode == TriggerMode::kHardware) {
    return MakeError(ErrorCode::kUnsupported,
                     "{}: a plain display has no trigger output; trigger the camera in "
                     "software",
                     Describe());
  }
  return Ok();
}

std::optional<int> DisplayProjector::Showing() const {
  std::lock_guard lock(mutex_);
  return showing_;
}

uint64_t DisplayProjector::frames_shown() const {
  std::lock_guard lock(mutex_);
  return frames_;
}

Status DisplayProjector::CheckHealth() {
  if (window_->lost)
    return MakeError(ErrorCode::kDisconnected, "{}: the monitor or its window is gone", Describe());
  return Ok();
}

Status DisplayProjector::Reconnect(Milliseconds timeout, std::stop_token stop) {
  return RetryWithBackoff(Describe(), timeout, stop, 100, 1000, [&] {
    return Run(
        [this]() -> Status {
          window_->Close();
          TOILE_RETURN_IF_ERROR(OpenWindow());
          std::lock_guard lock(mutex_);
          for (const auto& p : sequence_.patterns) window_->textures.push_back(Texture(p));
          return Ok();
        },
        std::chrono::duration_cast<Milliseconds>(kOpenTimeout), "reopening the window");
  });
}

Status RegisterDisplayDrivers(DeviceRegistry& registry) {
  return registry.RegisterProjector(
      "display", "plain HDMI projector: full-screen patterns on a monitor (GLFW)",
      [](const ConfigNode& section) -> Result<std::unique_ptr<Projector>> {
        TOILE_ASSIGN_OR_RETURN(DisplayProjectorOptions options,
                               ReadDisplayProjectorOptions(section));
        TOILE_ASSIGN_OR_RETURN(auto projector, DisplayProjector::Open(std::move(options)));
        return std::unique_ptr<Projector>(std::move(projector));
      },
      CheckByReading(ReadDisplayProjectorOptions));
}

}  // namespace toile::drivers
