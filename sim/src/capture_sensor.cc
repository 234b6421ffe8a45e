// The sensor model: the projector's emission of a pattern and a camera's exposure of
// radiance (noise, response, bit depth, the Bayer mosaic).
#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/lafortune.h"
#include "toile/core/log.h"
#include "toile/core/ray_scene.h"
#include "toile/drivers/camera.h"
#include "toile/sim/capture.h"
#include "toile/sim/random.h"

namespace toile::sim {

Image<float> ProjectorEmission(ConstImageView<uint8_t> pattern,
                               const SimProjectorOptions& projector) {
  Image<float> emission(pattern.width(), pattern.height(), 1);
  float lut[256];
  for (int v = 0; v < 256; ++v) {
    lut[v] = float(projector.black_level +
                   (1 - projector.black_level) * std::pow(v / 255.0, projector.gamma));
  }
  for (int y = 0; y < pattern.height(); ++y)
    for (int x = 0; x < pattern.width(); ++x) emission(x, y) = lut[pattern(x, y)];
  if (projector.blur_px > 0) {
    cv::Mat mat = ToMat(emission);
    cv::GaussianBlur(mat, mat, cv::Size(0, 0), projector.blur_px, projector.blur_px,
                     cv::BORDER_REPLICATE);
  }
  return emission;
}

AnyImage Expose(const Image<float>& radiance, const SensorOptions& sensor, double exposure_us,
                double gain_db, uint64_t noise_key) {
  const int w = radiance.width(), h = radiance.height();
  const bool mosaic = sensor.color && sensor.mosaic;
  const int channels = sensor.color && !mosaic ? 3 : 1;
  const double e_per_dn = sensor.electrons_per_dn() / std::pow(10.0, gain_db / 20.0);
  const double max_dn = sensor.max_dn();
  const double scale = sensor.electrons_per_radiance_us * exposure_us;
  const double read2 = sensor.read_noise_e * sensor.read_noise_e;
  auto convert = [&](auto* out_image) {
    using T = std::remove_pointer_t<decltype(out_image->data())>;
    tbb::parallel_for(0, h, [&](int y) {
      for (int x = 0; x < w; ++x) {
        const float* in = radiance.view().pixel(x, y);
        CounterRng rng(noise_key, uint64_t(y) * w + x);
        for (int c = 0; c < channels; ++c) {
          const double l = mosaic         ? in[(x & 1) + (y & 1)]
                           : sensor.color ? in[c]
                                          : (in[0] + in[1] + in[2]) / 3.0;
          const double mean = std::max(0.0, l * scale);
          double electrons = mean;
          if (sensor.noise) {
            if (mean > 64) {
              // Shot and read noise together: a normal of variance mean + read^2 (the normal
              // approximation of the Poisson count is exact to well under the read noise here).
              electrons =
                  std::min(mean + std::sqrt(mean + read2) * rng.Gaussian(), sensor.full_well_e);
            } else {
              electrons = rng.Poisson(mean) + sensor.read_noise_e * rng.Gaussian();
            }
          }
          electrons = std::min(electrons, sensor.full_well_e);
          double dn = sensor.dark_level_dn + electrons / e_per_dn;
          if (sensor.gamma != 1.0) {
            const double linear =
                std::clamp((dn - sensor.dark_level_dn) / (max_dn - sensor.dark_level_dn), 0.0, 1.0);
            dn = sensor.dark_level_dn +
                 (max_dn - sensor.dark_level_dn) * std::pow(linear, 1.0 / sensor.gamma);
          }
          (*out_image)(x, y, c) = static_cast<T>(std::clamp(std::round(dn), 0.0, max_dn));
        }
      }
    });
  };
  if (sensor.bit_depth == 8) {
    Image<uint8_t> out(w, h, channels);
    convert(&out);
    return out;
  }
  Image<uint16_t> out(w, h, channels);
  convert(&out);
  return out;
}

}  // namespace toile::sim
