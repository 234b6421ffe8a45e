// Colorimetry, the one definition that the colour calibration, the copy's colour space and the
// colour report share: CIE XYZ (1931 2° observer, Y = 1 for the white), CIE 1976 L*a*b* and
// L*C*h relative to a white point, the sRGB / Rec. 709 primaries and transfer, Bradford's
// chromatic adaptation, and the CIE colour differences ΔE*ab (1976) and ΔE00 (CIEDE2000, as
// Sharma, Wu and Dalal's implementation notes state it, Color Res. Appl. 30(1), 2005).
#pragma once

#include <Eigen/Core>

namespace toile {

using Xyz = Eigen::Vector3d;  // CIE XYZ, the white's Y = 1
using Lab = Eigen::Vector3d;  // L* (0-100), a*, b*

// The CIE illuminants' white points (1931 2° observer, Y = 1; ASTM E308's tables).
inline const Xyz kWhiteD50{0.96422, 1.0, 0.82521};
inline const Xyz kWhiteD65{0.95047, 1.0, 1.08883};

Lab XyzToLab(const Xyz& xyz, const Xyz& white);
Xyz LabToXyz(const Lab& lab, const Xyz& white);
// L*, C*ab and h_ab in degrees [0, 360); h is 0 for a neutral (a* = b* = 0).
Eigen::Vector3d LabToLch(const Lab& lab);

// Linear sRGB (Rec. 709 primaries, D65 white; 1, 1, 1 is the white) and CIE XYZ (IEC 61966-2-1).
Xyz LinearSrgbToXyz(const Eigen::Vector3d& rgb);
Eigen::Vector3d XyzToLinearSrgb(const Xyz& xyz);
// The sRGB transfer: linear [0, 1] -> encoded [0, 1] (clamped), and back.
double SrgbEncode(double linear);
double SrgbDecode(double encoded);

// Bradford's chromatic adaptation from one white to another: the matrix that takes a colour seen
// under `from` to the corresponding colour under `to` (ICC's choice for D65 -> D50).
Eigen::Matrix3d BradfordAdaptation(const Xyz& from, const Xyz& to);

// ΔE*ab: the Euclidean distance in L*a*b*.
double DeltaE76(const Lab& a, const Lab& b);

// CIEDE2000 with its parametric factors (1, 1, 1: the reference conditions). Symmetric in its
// two colours; the hue difference and the mean hue follow Sharma et al.'s notes where a chroma
// is zero (the difference is 0, the mean the sum).
struct DeltaE2000Weights {
  double k_l = 1, k_c = 1, k_h = 1;
};
double DeltaE2000(const Lab& a, const Lab& b, const DeltaE2000Weights& weights = {});

}  // namespace toile
