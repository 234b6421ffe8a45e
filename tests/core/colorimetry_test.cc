// Colorimetry against published figures: CIEDE2000 against Sharma, Wu and Dalal's 34 test pairs
// (Color Res. Appl. 30(1), 2005, Table 1), and the L*a*b*, sRGB and Bradford conversions against
// their defining properties and well-known values.
#include "toile/core/colorimetry.h"

#include <gtest/gtest.h>

#include <array>
#include <random>

namespace toile {
namespace {

struct SharmaPair {
  std::array<double, 3> lab1, lab2;
  double delta_e;
};

// Table 1 of the notes: each pair and its ΔE00 to four places.
constexpr SharmaPair kSharma[] = {
    {{50.0000, 2.6772, -79.7751}, {50.0000, 0.0000, -82.7485}, 2.0425},
    {{50.0000, 3.1571, -77.2803}, {50.0000, 0.0000, -82.7485}, 2.8615},
    {{50.0000, 2.8361, -74.0200}, {50.0000, 0.0000, -82.7485}, 3.4412},
    {{50.0000, -1.3802, -84.2814}, {50.0000, 0.0000, -82.7485}, 1.0000},
    {{50.0000, -1.1848, -84.8006}, {50.0000, 0.0000, -82.7485}, 1.0000},
    {{50.0000, -0.9009, -85.5211}, {50.0000, 0.0000, -82.7485}, 1.0000},
    {{50.0000, 0.0000, 0.0000}, {50.0000, -1.0000, 2.0000}, 2.3669},
    {{50.0000, -1.0000, 2.0000}, {50.0000, 0.0000, 0.0000}, 2.3669},
    {{50.0000, 2.4900, -0.0010}, {50.0000, -2.4900, 0.0009}, 7.1792},
    {{50.0000, 2.4900, -0.0010}, {50.0000, -2.4900, 0.0010}, 7.1792},
    {{50.0000, 2.4900, -0.0010}, {50.0000, -2.4900, 0.0011}, 7.2195},
    {{50.0000, 2.4900, -0.0010}, {50.0000, -2.4900, 0.0012}, 7.2195},
    {{50.0000, -0.0010, 2.4900}, {50.0000, 0.0009, -2.4900}, 4.8045},
    {{50.0000, -0.0010, 2.4900}, {50.0000, 0.0010, -2.4900}, 4.8045},
    {{50.0000, -0.0010, 2.4900}, {50.0000, 0.0011, -2.4900}, 4.7461},
    {{50.0000, 2.5000, 0.0000}, {50.0000, 0.0000, -2.5000}, 4.3065},
    {{50.0000, 2.5000, 0.0000}, {73.0000, 25.0000, -18.0000}, 27.1492},
    {{50.0000, 2.5000, 0.0000}, {61.0000, -5.0000, 29.0000}, 22.8977},
    {{50.0000, 2.5000, 0.0000}, {56.0000, -27.0000, -3.0000}, 31.9030},
    {{50.0000, 2.5000, 0.0000}, {58.0000, 24.0000, 15.0000}, 19.4535},
    {{50.0000, 2.5000, 0.0000}, {50.0000, 3.1736, 0.5854}, 1.0000},
    {{50.0000, 2.5000, 0.0000}, {50.0000, 3.2972, 0.0000}, 1.0000},
    {{50.0000, 2.5000, 0.0000}, {50.0000, 1.8634, 0.5757}, 1.0000},
    {{50.0000, 2.5000, 0.0000}, {50.0000, 3.2592, 0.3350}, 1.0000},
    {{60.2574, -34.0099, 36.2677}, {60.4626, -34.1751, 39.4387}, 1.2644},
    {{63.0109, -31.0961, -5.8663}, {62.8187, -29.7946, -4.0864}, 1.2630},
    {{61.2901, 3.7196, -5.3901}, {61.4292, 2.2480, -4.9620}, 1.8731},
    {{35.0831, -44.1164, 3.7933}, {35.0232, -40.0716, 1.5901}, 1.8645},
    {{22.7233, 20.0904, -46.6940}, {23.0331, 14.9730, -42.5619}, 2.0373},
    {{36.4612, 47.8580, 18.3852}, {36.2715, 50.5065, 21.2231}, 1.4146},
    {{90.8027, -2.0831, 1.4410}, {91.1528, -1.6435, 0.0447}, 1.4441},
    {{90.9257, -0.5406, -0.9208}, {88.6381, -0.8985, -0.7239}, 1.5381},
    {{6.7747, -0.2908, -2.4247}, {5.8714, -0.0985, -2.2286}, 0.6377},
    {{2.0776, 0.0795, -1.1350}, {0.9033, -0.0636, -0.5514}, 0.9082},
};

Lab ToLab(const std::array<double, 3>& v) { return Lab(v[0], v[1], v[2]); }

TEST(Colorimetry, DeltaE2000MatchesSharmasThirtyFourPairs) {
  int pair = 0;
  for (const SharmaPair& p : kSharma) {
    ++pair;
    const Lab a = ToLab(p.lab1), b = ToLab(p.lab2);
    // The published values are rounded to four places.
    EXPECT_NEAR(DeltaE2000(a, b), p.delta_e, 0.5e-4) << "pair " << pair;
    EXPECT_NEAR(DeltaE2000(b, a), DeltaE2000(a, b), 1e-12) << "pair " << pair << " swapped";
  }
  EXPECT_EQ(pair, 34);
  EXPECT_EQ(DeltaE2000(Lab(50, 10, -5), Lab(50, 10, -5)), 0.0);
  // The parametric factors divide their terms: a lightness difference alone halves at k_L = 2.
  const Lab dark(40, 0, 0), light(45, 0, 0);
  EXPECT_NEAR(DeltaE2000(dark, light, {.k_l = 2}), DeltaE2000(dark, light) / 2, 1e-12);
}

TEST(Colorimetry, LabIsCiesAndRoundTrips) {
  EXPECT_NEAR((XyzToLab(kWhiteD50, kWhiteD50) - Lab(100, 0, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((XyzToLab(Xyz(0, 0, 0), kWhiteD65) - Lab(0, 0, 0)).norm(), 0, 1e-12);
  // 18 % grey is L* 49.496; Y = 0.5 is 76.069.
  EXPECT_NEAR(XyzToLab(0.18 * kWhiteD65, kWhiteD65).x(), 49.4961, 1e-4);
  EXPECT_NEAR(XyzToLab(0.5 * kWhiteD65, kWhiteD65).x(), 76.0693, 1e-4);
  // Either side of the cube root's knee, and far out of gamut, the inverse is exact.
  std::mt19937 random(7);
  std::uniform_real_distribution<double> unit(0, 1);
  for (int i = 0; i < 1000; ++i) {
    const double scale = i % 2 ? 1.0 : 0.005;
    const Xyz xyz(scale * unit(random), scale * unit(random), scale * unit(random));
    EXPECT_NEAR((LabToXyz(XyzToLab(xyz, kWhiteD50), kWhiteD50) - xyz).norm(), 0, 1e-12);
  }
  const Eigen::Vector3d lch = LabToLch(Lab(50, -10, -10));
  EXPECT_NEAR(lch.y(), std::sqrt(200.0), 1e-12);
  EXPECT_NEAR(lch.z(), 225, 1e-12);
  EXPECT_EQ(LabToLch(Lab(50, 0, 0)).z(), 0);
}

TEST(Colorimetry, SrgbIsRec709UnderD65) {
  // The white is D65's; sRGB red, green and blue have their well-known L*a*b* (D65).
  EXPECT_NEAR((LinearSrgbToXyz(Eigen::Vector3d::Ones()) - kWhiteD65).norm(), 0, 1e-12);
  const Lab red = XyzToLab(LinearSrgbToXyz(Eigen::Vector3d(1, 0, 0)), kWhiteD65);
  EXPECT_NEAR(red.x(), 53.24, 0.01);
  EXPECT_NEAR(red.y(), 80.09, 0.02);
  EXPECT_NEAR(red.z(), 67.20, 0.02);
  const Xyz green = LinearSrgbToXyz(Eigen::Vector3d(0, 1, 0));
  EXPECT_NEAR(green.y(), 0.7152, 1e-4);  // Rec. 709's luminance weights
  EXPECT_NEAR(LinearSrgbToXyz(Eigen::Vector3d(0, 0, 1)).y(), 0.0722, 1e-4);
  const Eigen::Vector3d rgb(0.2, 0.5, 0.9);
  EXPECT_NEAR((XyzToLinearSrgb(LinearSrgbToXyz(rgb)) - rgb).norm(), 0, 1e-12);
  for (double v : {0.0, 0.002, 0.0031308, 0.01, 0.18, 0.5, 1.0})
    EXPECT_NEAR(SrgbDecode(SrgbEncode(v)), v, 1e-12) << v;
  EXPECT_NEAR(SrgbEncode(0.18), 0.4614, 1e-4);
  EXPECT_NEAR(SrgbEncode(2.0), 1.0, 1e-12);  // clamped
}

TEST(Colorimetry, BradfordTakesOneWhiteOntoTheOther) {
  const Eigen::Matrix3d d65_to_d50 = BradfordAdaptation(kWhiteD65, kWhiteD50);
  EXPECT_NEAR((d65_to_d50 * kWhiteD65 - kWhiteD50).norm(), 0, 1e-12);
  EXPECT_NEAR(
      (BradfordAdaptation(kWhiteD50, kWhiteD65) * d65_to_d50 - Eigen::Matrix3d::Identity()).norm(),
      0, 1e-12);
  // Lindbloom's published D65 -> D50 Bradford matrix (the same two whites), to its seven places.
  Eigen::Matrix3d published;
  published << 1.0478112, 0.0228866, -0.0501270, 0.0295424, 0.9904844, -0.0170491, -0.0092345,
      0.0150436, 0.7521316;
  EXPECT_LT((d65_to_d50 - published).cwiseAbs().maxCoeff(), 1e-6);
}

}  // namespace
}  // namespace toile
