#include "toile/sim/gige_camera.h"

#include <arv.h>

#include <cstring>
#include <thread>

#include "toile/core/log.h"

namespace toile::sim {
SimGigeCamera::SimGigeCamera(std::shared_ptr<SimWorld> world, std::string serial, ShowingFn showing)
    : world_(std::move(world)), serial_(std::move(serial)), showing_(std::move(showing)) {}

Result<std::unique_ptr<SimGigeCamera>> SimGigeCamera::Start(std::shared_ptr<SimWorld> world,
                                                            std::string serial, ShowingFn showing,
                                                            double frame_rate_hz) {
  if (serial.empty())
    return MakeError(ErrorCode::kInvalidArgument, "a simulated GigE camera needs a serial number");
  std::unique_ptr<SimGigeCamera> camera(
      new SimGigeCamera(std::move(world), std::move(serial), std::move(showing)));
  camera->camera_ = arv_gv_fake_camera_new("lo", camera->serial_.c_str());
  if (!camera->camera_ || !arv_gv_fake_camera_is_running(camera->camera_)) {
    return MakeError(ErrorCode::kIo,
                     "cannot start the simulated GigE camera {} on the loopback interface 'lo'",
                     camera->serial_);
  }
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(camera->camera_);
  const auto& intrinsics = camera->world_->rig().camera.intrinsics;
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, intrinsics.width);
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_HEIGHT, intrinsics.height);
  arv_fake_camera_set_trigger_frequency(fake, frame_rate_hz);
  arv_fake_camera_set_fill_pattern(
      fake,
      [](ArvBuffer* buffer, void* self, guint32 exposure_us, guint32 gain, ArvPixelFormat format) {
        static_cast<SimGigeCamera*>(self)->Fill(buffer, exposure_us, gain, format);
      },
      camera.get());
  Logger("sim")->info("simulated GigE camera {} on 127.0.0.1 ({}x{})", camera->device_id(),
                      intrinsics.width, intrinsics.height);
  return camera;
}

SimGigeCamera::~SimGigeCamera() {
  if (camera_) g_object_unref(camera_);
}

void SimGigeCamera::Fill(void* opaque, uint32_t exposure_us, uint32_t gain, uint32_t pixel_format) {
  auto* buffer = static_cast<ArvBuffer*>(opaque);
  const int width = arv_buffer_get_image_width(buffer);
  const int height = arv_buffer_get_image_height(buffer);
  const auto& rig = world_->rig();
  // Mono8 and Mono16 as rendered; BayerRG8 as a colour camera's RGGB mosaic.
  const bool bayer = pixel_format == ARV_PIXEL_FORMAT_BAYER_RG_8;
  SensorOptions sensor =
      rig.camera.sensor.AtDepth(pixel_format == ARV_PIXEL_FORMAT_MONO_8 || bayer ? 8 : 16);
  sensor.color = sensor.mosaic = bayer;
  RenderedFrame rendered{
      showing_ ? showing_() : std::nullopt,
      world_->Capture(std::max<uint32_t>(exposure_us, 1), static_cast<double>(gain), sensor),
      static_cast<double>(exposure_us)};
  size_t size = 0;
  auto* data = static_cast<uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
  std::visit(
      [&](const auto& image) {
        using T = typename std::decay_t<decltype(image)>::value_type;
        if (image.width() != width || image.height() != height) {
          Logger("sim")->error(
              "{}: the client set a {}x{} region; the simulated camera renders {}x{}", device_id(),
              width, height, image.width(), image.height());
          return;
        }
        std::memcpy(data, image.data(), static_cast<size_t>(width) * height * sizeof(T));
      },
      rendered.image);
  drivers::SleepMilliseconds(latency_ms_);
  frames_.Add(static_cast<uint32_t>(arv_buffer_get_frame_id(buffer)), std::move(rendered));
}

}  // namespace toile::sim
