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

namespace {

// A camera's conversion of one sample's radiance to DN: electrons with their shot and read
// noise, the full well, the gain, the response curve.
struct SensorModel {
  SensorModel(const SensorOptions& options, double exposure_us, double gain_db)
      : sensor(options),
        e_per_dn(options.electrons_per_dn() / std::pow(10.0, gain_db / 20.0)),
        max_dn(options.max_dn()),
        scale(options.electrons_per_radiance_us * exposure_us) {}

  double Dn(double radiance, CounterRng& rng) const {
    const double mean = std::max(0.0, radiance * scale);
    double electrons = mean;
    if (sensor.noise) {
      const double read = sensor.read_noise_e;
      // Above 64 electrons shot and read noise together: a normal of variance mean + read^2
      // (the normal approximation of the Poisson count is exact to well under the read noise).
      electrons = mean > 64 ? mean + std::sqrt(mean + read * read) * rng.Gaussian()
                            : rng.Poisson(mean) + read * rng.Gaussian();
    }
    double dn = sensor.dark_level_dn + std::min(electrons, sensor.full_well_e) / e_per_dn;
    if (sensor.gamma != 1.0) {
      const double range = max_dn - sensor.dark_level_dn;
      const double linear = std::clamp((dn - sensor.dark_level_dn) / range, 0.0, 1.0);
      dn = sensor.dark_level_dn + range * std::pow(linear, 1.0 / sensor.gamma);
    }
    return std::floor(std::clamp(dn, 0.0, max_dn) + 0.5);
  }

  const SensorOptions& sensor;
  const double e_per_dn, max_dn, scale;
};

}  // namespace

AnyImage Expose(const Image<float>& radiance, const SensorOptions& sensor, double exposure_us,
                double gain_db, uint64_t noise_key) {
  const int w = radiance.width(), h = radiance.height();
  const bool mosaic = sensor.color && sensor.mosaic;
  const int channels = sensor.color && !mosaic ? 3 : 1;
  const SensorModel model(sensor, exposure_us, gain_db);
  auto convert = [&](auto* out_image) {
    using T = std::remove_pointer_t<decltype(out_image->data())>;
    // One stream of numbers a row: the same frame whichever thread exposes which row.
    tbb::parallel_for(0, h, [&](int y) {
      CounterRng rng(noise_key, uint64_t(y));
      for (int x = 0; x < w; ++x) {
        const float* in = radiance.view().pixel(x, y);
        for (int c = 0; c < channels; ++c) {
          const double l = mosaic         ? in[(x & 1) + (y & 1)]
                           : sensor.color ? in[c]
                                          : (in[0] + in[1] + in[2]) / 3.0;
          (*out_image)(x, y, c) = static_cast<T>(model.Dn(l, rng));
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
