// toile localise: the camera at a new viewpoint, found by the codes it sees and the 3D map.
#include <numbers>
#include <opencv2/core.hpp>

#include "commands.h"
#include "toile/calibration/localise.h"
#include "toile/core/files.h"
#include "toile/core/progress.h"
#include "toile/processing/structured_light/scan_decode.h"

namespace toile::cli {
namespace {

struct LocaliseArgs {
  std::string recording, map, calibration, out, options;
};

struct LocaliseFileOptions {
  calibration::LocaliseOptions localise;
  processing::DecodeOptions decode;
  template <typename V>
  void Fields(V& v) {
    v("localise", localise);
    v("decode", decode);
  }
  Status Validate() const {
    return Check()
        .Nested("localise", localise.Validate())
        .Nested("decode", decode.Validate())
        .Done();
  }
};

Status WritePose(const std::filesystem::path& path, const calibration::Localisation& l,
                 const std::string& source) {
  cv::FileStorage fs(
      ".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  fs << "format"
     << "toile-pose"
     << "format_version" << 1 << "source" << source;
  WriteTransform(fs, "view_from_camera", l.view_from_camera.rodrigues(),
                 l.view_from_camera.translation());
  fs << "correspondences" << int(l.correspondences) << "inliers" << int(l.inliers) << "rms_px"
     << l.rms_px;
  return WriteFileAtomic(path, fs.releaseAndGetString());
}

int RunLocalise(const LocaliseArgs& args) {
  auto loaded = LoadOptions<LocaliseFileOptions>(args.options);
  if (!loaded) return Fail(loaded.error().message());
  const LocaliseFileOptions& options = *loaded;
  auto calibration = ReadCalibration(args.calibration);
  if (!calibration) return Fail(calibration.error().message());
  auto map = processing::ReadMap(args.map);
  if (!map) return Fail(map.error().message());
  auto recording = ReadRecording(args.recording);
  if (!recording) return Fail(recording.error().message());
  if (auto fits = CheckFramesMatchCamera(*recording, calibration->camera.width,
                                         calibration->camera.height, args.calibration);
      !fits)
    return Fail(fits.error().message());
  if (!args.out.empty()) {
    if (auto ok = PrepareOutputFile(args.out, "--out"); !ok) return Fail(ok.error().message());
  }
  ProgressBar bar("decoding the view", 1);
  auto decoded = processing::DecodeGeometryScan(*recording, options.decode, ProgressTo(bar));
  if (!decoded) return Fail(bar, decoded.error().message());
  bar.SetDetail("finding the pose");
  auto found = calibration::Localise(*map, decoded->merged, *calibration, options.localise);
  if (!found) return Fail(bar, fmt::format("{}: {}", args.recording, found.error().message()));
  bar.Finish();
  const Eigen::Vector3d r = found->view_from_camera.rodrigues(),
                        t = found->view_from_camera.translation();
  fmt::print(
      "view_from_camera: rotation {:.6f} {:.6f} {:.6f} rad ({:.4f} deg), translation {:.4f} {:.4f} "
      "{:.4f} mm\n",
      r.x(), r.y(), r.z(), r.norm() * 180 / std::numbers::pi, t.x(), t.y(), t.z());
  fmt::print("correspondences {}, inliers {} ({:.2f} %), reprojection RMS {:.4f} px\n",
             found->correspondences, found->inliers,
             100.0 * double(found->inliers) / double(found->correspondences), found->rms_px);
  if (!args.out.empty()) {
    if (auto ok = WritePose(args.out, *found, args.recording); !ok)
      return Fail(ok.error().message());
    fmt::print("-> {}\n", args.out);
  }
  return 0;
}

}  // namespace

void AddLocaliseCommand(CLI::App& app, int& exit_code) {
  auto* command = app.add_subcommand(
      "localise", "find the camera at a new viewpoint from the codes it sees and the 3D map");
  auto args = std::make_shared<LocaliseArgs>();
  command->add_option("RECORDING", args->recording, "a geometry scan taken from the new viewpoint")
      ->required()
      ->check(CLI::ExistingDirectory);
  command
      ->add_option("--map", args->map, "the 3D map of the reference geometry scan (toile decode)")
      ->required()
      ->check(CLI::ExistingFile);
  command
      ->add_option("--calibration", args->calibration, "the rig's calibration, with its projector")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("--out", args->out, "write the pose here (YAML, docs/calibration.md)");
  command->add_option("--options", args->options, "every option (YAML: localise:, decode:)")
      ->check(CLI::ExistingFile);
  command->footer(
      "Example: toile localise sessions/view2 --map map.exr --calibration calibration.yaml --out "
      "view2-pose.yaml\n");
  command->callback([args, &exit_code] { exit_code = RunLocalise(*args); });
}

}  // namespace toile::cli
