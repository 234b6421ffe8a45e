// The channel-order check of the CLI tests: does an image a command wrote have its colours where
// a reference has them? Usage:
//   colour_check like IMAGE REFERENCE [--bayer-rg]
//                                       the red-minus-blue chroma of 8 x 6 blocks of IMAGE follows
//                                       REFERENCE's (correlation >= 0.5; R and B swapped give < 0);
//                                       --bayer-rg: a one-channel REFERENCE is an RGGB raw frame
//   colour_check mean IMAGE R,G,B TOL   the mean colour of IMAGE's non-black pixels is R,G,B +- TOL
//   colour_check has IMAGE R,G,B TOL    some pixel of IMAGE is R,G,B +- TOL (a drawing's colour)
// Exit status 0 when it holds, 1 when not (with the figures), 2 for bad arguments.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "toile/core/error.h"
#include "toile/core/image_io.h"

namespace {

using toile::Image;

// An RGGB mosaic (BayerRG, a raw frame) as RGB at half the size.
Image<float> FromBayerRg(const Image<float>& raw) {
  Image<float> rgb(raw.width() / 2, raw.height() / 2, 3);
  for (int y = 0; y < rgb.height(); ++y)
    for (int x = 0; x < rgb.width(); ++x) {
      rgb(x, y, 0) = raw(2 * x, 2 * y);
      rgb(x, y, 1) = 0.5f * (raw(2 * x + 1, 2 * y) + raw(2 * x, 2 * y + 1));
      rgb(x, y, 2) = raw(2 * x + 1, 2 * y + 1);
    }
  return rgb;
}

Image<float> Rgb(const char* path, bool bayer_rg = false) {
  auto any = toile::ReadImage(path);
  if (!any) {
    std::fprintf(stderr, "colour_check: %s\n", any.error().message().c_str());
    std::exit(2);
  }
  Image<float> f = toile::FloatOf(*any);
  if (bayer_rg && f.channels() == 1) return FromBayerRg(f);
  if (f.channels() < 3) {
    std::fprintf(stderr, "colour_check: %s has %d channel(s), not a colour image\n", path,
                 f.channels());
    std::exit(2);
  }
  return f;
}

// Mean (R - B) / (R + G + B) of each block of a cols x rows grid, over pixels that are not black.
std::vector<double> BlockChroma(const Image<float>& f, int cols, int rows) {
  std::vector<double> sum(size_t(cols * rows), 0), n(size_t(cols * rows), 0);
  for (int y = 0; y < f.height(); ++y)
    for (int x = 0; x < f.width(); ++x) {
      const double r = f(x, y, 0), g = f(x, y, 1), b = f(x, y, 2), total = r + g + b;
      if (!(total > 1e-3 * 3 * 255) || !std::isfinite(total)) continue;
      const size_t k = size_t(y * rows / f.height()) * size_t(cols) + size_t(x * cols / f.width());
      sum[k] += (r - b) / total;
      n[k] += 1;
    }
  for (size_t k = 0; k < sum.size(); ++k) sum[k] = n[k] > 0 ? sum[k] / n[k] : NAN;
  return sum;
}

int Like(const char* image, const char* reference, bool bayer_rg) {
  const auto a = BlockChroma(Rgb(image), 8, 6), b = BlockChroma(Rgb(reference, bayer_rg), 8, 6);
  double ma = 0, mb = 0, n = 0;
  for (size_t k = 0; k < a.size(); ++k)
    if (std::isfinite(a[k]) && std::isfinite(b[k])) ma += a[k], mb += b[k], n += 1;
  if (n < 8) {
    std::fprintf(stderr, "colour_check: %s and %s share %g blocks with colour\n", image, reference,
                 n);
    return 1;
  }
  ma /= n, mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t k = 0; k < a.size(); ++k)
    if (std::isfinite(a[k]) && std::isfinite(b[k])) {
      sab += (a[k] - ma) * (b[k] - mb);
      saa += (a[k] - ma) * (a[k] - ma);
      sbb += (b[k] - mb) * (b[k] - mb);
    }
  const double r = sab / std::sqrt(std::max(saa * sbb, 1e-30));
  std::printf("%s against %s: red-minus-blue correlation %.3f over %g blocks\n", image, reference,
              r, n);
  return r >= 0.5 ? 0 : 1;
}

bool ParseRgb(const char* text, double (&rgb)[3]) {
  return std::sscanf(text, "%lf,%lf,%lf", &rgb[0], &rgb[1], &rgb[2]) == 3;
}

int Has(const char* image, const char* expected, double tolerance) {
  double want[3];
  if (!ParseRgb(expected, want)) return 2;
  const Image<float> f = Rgb(image);
  size_t n = 0;
  for (int y = 0; y < f.height(); ++y)
    for (int x = 0; x < f.width(); ++x) {
      bool near = true;
      for (int c = 0; c < 3; ++c) near = near && std::abs(f(x, y, c) - want[c]) <= tolerance;
      n += near;
    }
  std::printf("%s: %zu pixels within %g of %s\n", image, n, tolerance, expected);
  return n > 0 ? 0 : 1;
}

int Mean(const char* image, const char* expected, double tolerance) {
  double want[3];
  if (!ParseRgb(expected, want)) return 2;
  const Image<float> f = Rgb(image);
  double sum[3] = {0, 0, 0}, n = 0;
  for (int y = 0; y < f.height(); ++y)
    for (int x = 0; x < f.width(); ++x) {
      if (f(x, y, 0) + f(x, y, 1) + f(x, y, 2) <= 0) continue;
      for (int c = 0; c < 3; ++c) sum[c] += f(x, y, c);
      n += 1;
    }
  bool ok = n > 0;
  for (int c = 0; c < 3; ++c) {
    sum[c] /= std::max(n, 1.0);
    ok = ok && std::abs(sum[c] - want[c]) <= tolerance;
  }
  std::printf("%s: mean colour %.1f, %.1f, %.1f (expected %s +- %g)\n", image, sum[0], sum[1],
              sum[2], expected, tolerance);
  return ok ? 0 : 1;
}

// The command line: 0 when the check holds, 1 when it does not, 2 on bad usage.
int Run(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "like" && (argc == 4 || (argc == 5 && std::string(argv[4]) == "--bayer-rg")))
    return Like(argv[2], argv[3], argc == 5);
  if (mode == "mean" && argc == 5) return Mean(argv[2], argv[3], std::atof(argv[4]));
  if (mode == "has" && argc == 5) return Has(argv[2], argv[3], std::atof(argv[4]));
  std::fprintf(
      stderr,
      "usage: colour_check like IMAGE REFERENCE [--bayer-rg] | colour_check mean|has IMAGE "
      "R,G,B TOL\n"
      "Example: colour_check mean rti-fit/normals.png 128,128,255 40\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (...) {
    return toile::ReportEscapedException("colour_check");
  }
}
