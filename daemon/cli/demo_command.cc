// toile demo: the main job on the simulated rig, through real protocol peers where they exist:
// the camera is Aravis' fake GigE Vision camera on loopback (rendering the simulated world), the
// light arm a Modbus TCP controller on loopback (the simulated world's lamp follows it), the
// projector the simulated one. toiled's session code runs the rig's calibration plans and the
// calibration is made from them; then it scans (geometry, then reflectance), its
// processing makes the digital copy, and the summary is measured against the simulator's truth.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "demo.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/progress.h"
#include "toile/daemon/processing.h"
#include "toile/daemon/session.h"
#include "toile/daemon/sim_truth.h"
#include "toile/drivers/sim_arm_server.h"
#include "toile/processing/heightfield/fusion.h"
#include "toile/render/renderer.h"
#include "toile/sim/capture.h"
#include "toile/sim/gige_camera.h"
#include "toile/sim/painting.h"
#include "toile/sim/rig.h"
#include "toile/sim/scores.h"

namespace toile::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct DemoArgs {
  std::string rig, out = "demo", summary;
  int holdout = 8;
  bool figures = false;
  bool truth_calibration = false;
};

// A 3D map against the truth: its form (the relief, aligned by the best similarity) and its
// absolute position, and that similarity.
struct MapScores {
  sim::MapScore relief, absolute;
  sim::NormalScore normals;
  double scale_ppm = 0, translation_um = 0, rotation_deg = 0;
  Eigen::Matrix4d truth_from_map = Eigen::Matrix4d::Identity();  // the similarity

  nlohmann::json Absolute() const {
    return {{"rms_um", absolute.rms_um},
            {"median_um", absolute.median_um},
            {"similarity",
             {{"scale_ppm", scale_ppm},
              {"translation_um", translation_um},
              {"rotation_deg", rotation_deg}}}};
  }
};

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// toiled's configuration of the demo rig: the fake GigE camera, the simulated projector, the
// Modbus arm on `arm_port`; the rig file's scan; every `holdout`-th lamp position held out.
Result<daemon::DaemonConfig> DemoConfig(const fs::path& rig_file, const sim::SimRigOptions& rig,
                                        const std::string& camera_id, int arm_port,
                                        const DemoArgs& args) {
  daemon::DaemonConfig config;
  const std::string text = fmt::format(
      "camera: {{driver: aravis, id: \"{}\"}}\n"
      "projector: {{driver: sim, rig: \"{}\"}}\n"
      "arm: {{driver: modbus-tcp, host: 127.0.0.1, port: {}}}\n",
      camera_id, rig_file.string(), arm_port);
  TOILE_ASSIGN_OR_RETURN(ConfigNode devices, ConfigNode::LoadString(text, "<toile demo>"));
  config.devices.camera = devices.Child("camera");
  config.devices.projector = devices.Child("projector");
  config.devices.arm = devices.Child("arm");
  config.scan = rig.scan;
  // The fake camera's colour format is 8-bit (the decoder's contrast threshold is a share of
  // full scale).
  config.scan.pixel_format = drivers::PixelFormat::kBayerRG8;
  // The rig file's calibration plans, in the same camera format, on every board pose of the plan
  // and about 16 of the scan's lamp positions (the arm's model and the lamp's carry the others).
  config.plans = PlansOf(rig).plans;
  config.plans.calibration.pixel_format = config.plans.arm.pixel_format =
      config.plans.radiometry.pixel_format = drivers::PixelFormat::kBayerRG8;
  config.plans.arm.lamp_stride = config.plans.radiometry.lamp_stride =
      std::max(1, int(rig.scan.LampPositions().size()) / 16);
  // At 8 bits the quantisation is sixteen times coarser: the sphere's highlights four times
  // longer, so that the faint ones stand clear of it (saturated ones are left out), and the white
  // target under the lamps three times, which reaches a quarter of full scale at most otherwise.
  config.plans.arm.highlight_exposure_us *= 4;
  config.plans.radiometry.lamp_exposure_us *= 3;
  config.storage.margin_mb = 64;
  config.processing.reflectance.holdout = args.holdout;
  config.processing.figures = args.figures;
  TOILE_RETURN_IF_ERROR(config.Validate());
  return config;
}

// A recorded photograph of the reflectance scan (the lamp nearest 45 degrees of elevation, the
// longest exposure) as an 8-bit picture, and the lamp's direction.
Result<std::pair<Image<uint8_t>, render::Light>> Photograph(const Recording& recording) {
  const EventDoc* best = nullptr;
  double best_score = 1e9;
  for (const EventDoc& e : recording.events) {
    if (e.stream != "reflectance" || e.frame.empty() || !e.data.contains("arm")) continue;
    const double elevation = e.data["arm"].value("elevation_deg", 0.0);
    const double score = std::abs(elevation - 45) - 1e-6 * e.data.value("exposure_us", 0.0);
    if (score < best_score) {
      best_score = score;
      best = &e;
    }
  }
  if (!best) return MakeError(ErrorCode::kNotFound, "the session holds no reflectance photograph");
  TOILE_ASSIGN_OR_RETURN(AnyImage frame, recording.LoadFrame(*best));
  cv::Mat m = std::visit([](auto& im) { return ToMat(im).clone(); }, frame);
  m.convertTo(m, CV_32F);
  double lo = 0, hi = 0;
  cv::minMaxLoc(m.reshape(1), &lo, &hi);
  cv::Mat picture;
  cv::pow(m / std::max(hi, 1.0), 1 / 2.2, picture);
  picture.convertTo(picture, CV_8U, 255);
  if (picture.channels() == 1) cv::cvtColor(picture, picture, cv::COLOR_GRAY2RGB);
  Image<uint8_t> out(picture.cols, picture.rows, 3);
  picture.copyTo(ToMat(out));
  render::Light light;
  light.azimuth_deg = best->data["arm"].value("azimuth_deg", 135.0);
  light.elevation_deg = best->data["arm"].value("elevation_deg", 45.0);
  return std::pair{std::move(out), light};
}

// The paper's Figure 1: a photograph, the flat textured plane, the hybrid render, side by side.
Status WriteFigureOne(const fs::path& file, const Recording& recording, const fs::path& copy_dir) {
  TOILE_ASSIGN_OR_RETURN(auto photo, Photograph(recording));
  TOILE_ASSIGN_OR_RETURN(processing::DigitalCopy flat, processing::ReadCopy(copy_dir));
  TOILE_ASSIGN_OR_RETURN(processing::DigitalCopy copy, processing::ReadCopy(copy_dir));
  for (int j = 0; j < flat.geometry.height(); ++j)
    for (int i = 0; i < flat.geometry.width(); ++i)
      flat.geometry(i, j, 1) = flat.geometry(i, j, 2) = 0;  // no relief at all
  auto flat_copy = std::make_shared<const processing::DigitalCopy>(std::move(flat));
  auto shared = std::make_shared<const processing::DigitalCopy>(std::move(copy));
  const int height = photo.first.height(), width = height * 4 / 3;
  std::vector<cv::Mat> panels{ToMat(photo.first).clone()};
  for (const auto& [source, mode] : {std::pair{flat_copy, render::RenderMode::kBump},
                                     std::pair{shared, render::RenderMode::kHybrid}}) {
    TOILE_ASSIGN_OR_RETURN(auto renderer, render::MakeRenderer(render::Backend::kCpu, source));
    render::RenderOptions options;
    options.mode = mode;
    options.blend = source->manifest.blend;
    options.supersampling = 2;
    const render::Camera camera =
        render::MakeCamera(*source, {.distance = render::ViewDistance::kFramed}, width, height);
    TOILE_ASSIGN_OR_RETURN(render::Frame frame, renderer->Render(camera, photo.second, options));
    panels.push_back(ToMat(render::ToPicture(frame)).clone());
  }
  for (cv::Mat& p : panels) {
    if (p.channels() == 4) cv::cvtColor(p, p, cv::COLOR_RGBA2RGB);
    cv::resize(p, p, cv::Size(int(std::lround(p.cols * double(height) / p.rows)), height));
  }
  cv::Mat row;
  cv::hconcat(panels, row);
  Image<uint8_t> out(row.cols, row.rows, 3);
  row.copyTo(ToMat(out));
  return WriteImage(file, out.view());
}

// The calibration's figures against the simulator's.
void PrintCalibration(const nlohmann::json& c) {
  const auto& camera = c["camera"];
  fmt::print(
      "  calibration     {} frames ({:.0f} s), solved in {:.0f} s; against the truth:\n"
      "    camera        reprojection {:.3f} px; fx {:+.3f} %, rays within {:.2f} px\n",
      c["frames"].get<int>(), c["seconds"]["scan"].get<double>(),
      c["seconds"]["solve"].get<double>(), camera["reprojection_rms_px"].get<double>(),
      camera["fx_error_percent"].get<double>(), camera["max_ray_error_px"].get<double>());
  if (c.contains("projector"))
    fmt::print(
        "    projector     reprojection {:.3f} px; fx {:+.3f} %, rays within {:.2f} px; its pose "
        "{:.3f} mm and {:.4f} deg off\n",
        c["projector"]["reprojection_rms_px"].get<double>(),
        c["projector"]["fx_error_percent"].get<double>(),
        c["projector"]["max_ray_error_px"].get<double>(),
        c["projector_from_camera"]["translation_error_mm"].get<double>(),
        c["projector_from_camera"]["rotation_error_deg"].get<double>());
  if (c.contains("canvas_depth"))
    fmt::print(
        "    the canvas    along the rays {:.1f} um (median; {:+.1f} signed), its shape "
        "{:.2f} um RMS once moved rigidly, scale {:+.0f} ppm\n",
        c["canvas_depth"]["median_error_um"].get<double>(),
        c["canvas_depth"]["signed_median_error_um"].get<double>(),
        c["canvas_depth"]["rigid_rms_um"].get<double>(),
        c["canvas_depth"]["scale_error_ppm"].get<double>());
  if (c.contains("arm"))
    fmt::print(
        "    lamp          directions {:.3f} deg RMS ({:.3f} max), positions {:.2f} mm RMS\n",
        c["arm"]["lamp_direction_rms_deg"].get<double>(),
        c["arm"]["lamp_direction_max_deg"].get<double>(),
        c["arm"]["lamp_position_rms_mm"].get<double>());
  if (c.contains("radiometry")) {
    const auto& r = c["radiometry"];
    const auto scale = r["lamp_scale_error_percent"].get<std::vector<double>>();
    fmt::print(
        "    radiometry    lamp scale {:+.2f} / {:+.2f} / {:+.2f} % (R/G/B), gamma {:+.4f}\n",
        scale[0], scale[1], scale[2], r["gamma_error"].get<double>());
  }
}

// The rig's protocol peers on loopback, rendering and moving one simulated world: Aravis' fake
// GigE camera and the Modbus TCP light arm.
struct DemoPeers {
  std::shared_ptr<sim::SimWorld> world;
  std::shared_ptr<sim::SimWorldPool> worlds;  // the world, served for the rig file
  std::unique_ptr<sim::SimGigeCamera> camera;
  std::unique_ptr<drivers::SimArmServer> arm;
};

Result<DemoPeers> StartPeers(const fs::path& rig_file, sim::SimRigOptions& rig) {
  ProgressBar setup("the simulated rig and its protocol peers", 3);
  // Aravis' fake camera offers colour in 8 bits (BayerRG8): the scan's format, at whose depth
  // the simulated sensor reads out, so that its exact calibration (dark level, full scale) is
  // that of the frames.
  rig.scan.pixel_format = drivers::PixelFormat::kBayerRG8;
  DemoPeers peers;
  TOILE_ASSIGN_OR_RETURN(peers.world, sim::SimWorld::Create(rig));
  peers.worlds = std::make_shared<sim::SimWorldPool>();
  peers.worlds->Put(rig_file, peers.world);
  setup.Update(1, "Aravis' fake GigE camera on loopback");
  // Its serial names this process: a second demo on the machine must not open this camera.
  TOILE_ASSIGN_OR_RETURN(
      peers.camera, sim::SimGigeCamera::Start(peers.world, fmt::format("DEMO-{}", ::getpid())));
  setup.Update(2, "the Modbus TCP light arm on loopback");
  drivers::SimArmServerOptions arm_options;
  arm_options.motion = rig.arm.Motion();
  arm_options.limits = rig.arm.limits;
  TOILE_ASSIGN_OR_RETURN(peers.arm, drivers::SimArmServer::ListenTcp(arm_options, "127.0.0.1", 0));
  sim::SimWorld& scene = *peers.world;
  peers.arm->SetListener({[&scene](const drivers::ArmPosition& p) { scene.StartMove(p); },
                          [&scene] { scene.StopArm(); },
                          [&scene](bool on, double intensity) { scene.SetLamp(on, intensity); }});
  peers.arm->Start();
  setup.Finish(
      fmt::format("camera {}, arm 127.0.0.1:{}", peers.camera->device_id(), peers.arm->port()));
  return peers;
}

// The session's processing, a progress bar a stage.
Result<daemon::ProcessingReport> ProcessShowingStages(const fs::path& session,
                                                      const RigCalibration& calibration,
                                                      const daemon::ProcessingOptions& options) {
  std::string stage;
  std::unique_ptr<ProgressBar> stage_bar;
  auto ended = daemon::ProcessSessionAndWait(
      session, calibration, options, {}, [&](const daemon::JobInfo& info) {
        if (info.state != daemon::JobState::kRunning || info.stage.empty()) return;
        if (info.stage != stage) {
          if (stage_bar) stage_bar->Finish();
          stage = info.stage;
          stage_bar = std::make_unique<ProgressBar>(
              fmt::format("{} ({}/{})", stage, info.stage_index, info.stages), 1);
        }
        if (info.total > 0) {
          stage_bar->SetTotal(info.total);
          stage_bar->Update(info.done);
        }
      });
  const bool succeeded = ended && ended->report;
  if (stage_bar && succeeded) stage_bar->Finish();
  if (stage_bar && !succeeded) stage_bar->Stop("failed");
  if (!ended) return std::unexpected(ended.error());
  if (!succeeded) return MakeError(ErrorCode::kInternal, "{}", ended->job.error);
  return std::move(*ended->report);
}

// The products against the truth, along each pixel's ray: the structured light's map and
// heightfield, and the copy's heightfield (fused).
struct DemoScores {
  MapScores sl_map, sl_heightfield, copy_heightfield;
  // The copy's frame (its texel 0 at the origin) in the calibrated camera's.
  Eigen::Matrix4d camera_from_copy = Eigen::Matrix4d::Identity();
};

Result<DemoScores> ScoreAgainstTruth(const fs::path& session,
                                     const daemon::SessionProducts& products, bool fused) {
  TOILE_ASSIGN_OR_RETURN(sim::TruePoints truth, sim::ReadCameraTruth(session / "truth"));
  TOILE_ASSIGN_OR_RETURN(processing::Map3D map, processing::ReadMap(products.map));
  // The relief (the form, once the similarity that a calibration's small errors make of the
  // whole scan is taken out) and the absolute position.
  const auto score_map = [&](const Image<float>& xyz, const Image<uint8_t>& valid) {
    const sim::MapAlignment aligned = sim::AlignMapToTruth(xyz, valid, truth);
    return MapScores{sim::ScoreMap(aligned.xyz, valid, truth),
                     sim::ScoreMap(xyz, valid, truth),
                     sim::ScoreMapNormals(aligned.xyz, valid, truth),
                     aligned.scale_ppm,
                     aligned.translation_um,
                     aligned.rotation_deg,
                     aligned.truth_from_map};
  };
  // A heightfield's scores, and where its texel 0 (the copy's origin) lies in the camera's frame.
  auto score_heightfield = [&](const fs::path& directory,
                               Eigen::Matrix4d& camera_from_copy) -> Result<MapScores> {
    TOILE_ASSIGN_OR_RETURN(processing::Heightfield hf, processing::ReadHeightfieldIn(directory));
    Eigen::Matrix4d canvas_from_copy = Eigen::Matrix4d::Identity();
    canvas_from_copy.topRightCorner<2, 1>() = Eigen::Vector2d(hf.origin_u_mm, hf.origin_v_mm);
    camera_from_copy = hf.canvas_from_camera.Inverse().matrix() * canvas_from_copy;
    const processing::Map3D on = processing::MapOnHeightfield(map, hf);
    return score_map(on.xyz, on.valid);
  };
  DemoScores out;
  Eigen::Matrix4d unused;
  out.sl_map = score_map(map.xyz, map.valid);
  TOILE_ASSIGN_OR_RETURN(out.sl_heightfield, score_heightfield(products.heightfield, unused));
  TOILE_ASSIGN_OR_RETURN(out.copy_heightfield,
                         score_heightfield(products.CopyHeightfield(fused), out.camera_from_copy));
  return out;
}

// The session's fit again, on the truth's geometry and calibration: the held-out PSNR that the
// camera, its stream and the model allow, which no better heightfield or calibration can pass.
Result<processing::ReflectanceReport> FitOnTheTruth(const Recording& recording,
                                                    const sim::SimWorld& world,
                                                    const daemon::TrueGeometry& truth,
                                                    const processing::ReflectanceOptions& options) {
  ProgressBar bar("the fit on the truth's geometry (the bound)", 1);
  auto fit =
      processing::FitReflectance({{&recording, {}}}, truth.heightfield, &truth.surroundings,
                                 world.renderer().TrueCalibration(), options, ProgressTo(bar));
  if (!fit) {
    bar.Stop("failed");
    return std::unexpected(fit.error().WithContext("the fit on the truth's geometry"));
  }
  bar.Finish(fmt::format("held-out PSNR {:.2f} dB", fit->report.holdout_psnr_db));
  return std::move(fit->report);
}

// The held-out lamp positions' PSNRs, each with its elevation.
nlohmann::json HeldOutByLight(const processing::ReflectanceReport& fit) {
  nlohmann::json out = nlohmann::json::array();
  for (const processing::HeldOutLight& l : fit.holdout_lights) out.push_back(l.ToJson());
  return out;
}

// summary.json: every figure of the run.
nlohmann::json DemoSummary(const fs::path& rig_file, size_t frames, const DemoScores& scores,
                           const daemon::ProcessingReport& processed, size_t boxes,
                           const std::optional<DemoCalibration>& calibrated,
                           const nlohmann::json& renders, double scan_seconds,
                           const processing::ReflectanceReport& on_truth) {
  const auto& fit = *processed.reflectance;
  const sim::MapScore& score = scores.copy_heightfield.relief;
  nlohmann::json summary{
      {"rig", rig_file.string()},
      {"camera", "aravis: Aravis' fake GigE Vision camera on loopback"},
      {"arm", "modbus-tcp: the simulated controller on loopback"},
      {"frames", frames},
      {"relief_rms_um", score.rms_um},
      {"relief_median_um", score.median_um},
      {"relief_to_surface_rms_um", score.surface_rms_um},
      {"relief_to_surface_median_um", score.surface_median_um},
      {"valid_fraction", score.valid_fraction()},
      {"normal_rms_deg", scores.copy_heightfield.normals.rms_deg},
      {"absolute", scores.copy_heightfield.Absolute()},
      {"structured_light",
       {{"relief_rms_um", scores.sl_map.relief.rms_um},
        {"relief_median_um", scores.sl_map.relief.median_um},
        {"relief_to_surface_rms_um", scores.sl_map.relief.surface_rms_um},
        {"absolute", scores.sl_map.Absolute()},
        {"heightfield_relief_rms_um", scores.sl_heightfield.relief.rms_um},
        {"heightfield_relief_median_um", scores.sl_heightfield.relief.median_um},
        {"heightfield_relief_to_surface_rms_um", scores.sl_heightfield.relief.surface_rms_um},
        {"heightfield_normal_rms_deg", scores.sl_heightfield.normals.rms_deg},
        {"held_out_psnr_db",
         processed.fusion ? processed.fusion->first_fit_holdout_psnr_db : fit.holdout_psnr_db}}},
      {"fused", bool(processed.fusion)},
      {"calibration", calibrated ? calibrated->summary
                                 : nlohmann::json{{"file", "the simulator's exact calibration"}}},
      {"heightfield",
       {{"width", processed.heightfield.width},
        {"height", processed.heightfield.height},
        {"pitch_mm", processed.heightfield.pitch_mm},
        {"max_height_mm", processed.heightfield.max_height_mm}}},
      {"boxes", boxes},
      {"fitted_fraction", double(fit.fitted) / double(std::max<size_t>(1, fit.texels))},
      {"held_out_lights", fit.held_out_lights},
      {"held_out_psnr_db", fit.holdout_psnr_db},
      {"held_out_psnr_behind_strokes_db", fit.holdout_psnr_shadowed_texels_db},
      {"held_out_by_light", HeldOutByLight(fit)},
      {"truth_geometry",
       {{"held_out_psnr_db", on_truth.holdout_psnr_db},
        {"held_out_psnr_behind_strokes_db", on_truth.holdout_psnr_shadowed_texels_db},
        {"held_out_by_light", HeldOutByLight(on_truth)}}},
      {"renders", renders},
      {"copy_bytes", processed.copy->written.total_bytes},
      {"copy_bytes_per_texel", processed.copy->written.bytes_per_texel},
      {"seconds", {{"scan", scan_seconds}}}};
  for (const auto& [name, seconds] : processed.stage_seconds) summary["seconds"][name] = seconds;
  return summary;
}

// The summary on the terminal, read from summary.json's figures.
void PrintSummary(const nlohmann::json& s, const daemon::ProcessingReport& processed,
                  const fs::path& copy, const fs::path& figure, const std::string& summary_file) {
  fmt::print(
      "\ntoile demo — the simulated rig through Aravis' fake GigE camera and a Modbus TCP arm\n");
  if (s["calibration"].contains("camera")) PrintCalibration(s["calibration"]);
  const double scan_seconds = s["seconds"]["scan"].get<double>();
  fmt::print("  scan            {} frames in {:.0f} s\n", s["frames"].get<size_t>(), scan_seconds);
  fmt::print(
      "  relief          {:.1f} um RMS against the truth (median {:.1f} um), {:.2f} % of the "
      "canvas measured: the copy's {} heightfield along the camera's rays, its form\n",
      s["relief_rms_um"].get<double>(), s["relief_median_um"].get<double>(),
      100 * s["valid_fraction"].get<double>(),
      s["fused"].get<bool>() ? "fused" : "structured-light");
  fmt::print(
      "                  {:.1f} um RMS (median {:.1f} um) to the true surface, normal to it "
      "(VDI/VDE 2634's form error; a pixel astride a cliff is not charged the cliff)\n",
      s["relief_to_surface_rms_um"].get<double>(), s["relief_to_surface_median_um"].get<double>());
  const auto& absolute = s["absolute"];
  fmt::print(
      "  absolute        {:.1f} um RMS (median {:.1f} um) before the best similarity onto the "
      "truth: scale {:+.0f} ppm, {:.0f} um, {:.4f} deg (the calibration's, issue 29)\n",
      absolute["rms_um"].get<double>(), absolute["median_um"].get<double>(),
      absolute["similarity"]["scale_ppm"].get<double>(),
      absolute["similarity"]["translation_um"].get<double>(),
      absolute["similarity"]["rotation_deg"].get<double>());
  fmt::print("  normals         {:.2f} deg RMS against the truth, at the camera's pixels\n",
             s["normal_rms_deg"].get<double>());
  const auto& sl = s["structured_light"];
  fmt::print(
      "  structured light its map {:.1f} um RMS (median {:.1f} um; {:.1f} to the surface); its "
      "heightfield {:.1f} um (median {:.1f} um; {:.1f} to the surface), normals {:.2f} deg, "
      "held-out PSNR {:.2f} dB\n",
      sl["relief_rms_um"].get<double>(), sl["relief_median_um"].get<double>(),
      sl["relief_to_surface_rms_um"].get<double>(), sl["heightfield_relief_rms_um"].get<double>(),
      sl["heightfield_relief_median_um"].get<double>(),
      sl["heightfield_relief_to_surface_rms_um"].get<double>(),
      sl["heightfield_normal_rms_deg"].get<double>(), sl["held_out_psnr_db"].get<double>());
  const auto& hf = s["heightfield"];
  fmt::print("  heightfield     {} x {} texels at {:.3f} mm, highest paint {:.2f} mm, {} boxes\n",
             hf["width"].get<int>(), hf["height"].get<int>(), hf["pitch_mm"].get<double>(),
             hf["max_height_mm"].get<double>(), s["boxes"].get<size_t>());
  fmt::print(
      "  reflectance     {:.1f} % of texels fitted; {} lamp positions held out: PSNR {:.2f} dB\n",
      100.0 * s["fitted_fraction"].get<double>(), s["held_out_lights"].get<int>(),
      s["held_out_psnr_db"].get<double>());
  fmt::print(
      "                  the same fit on the truth's geometry and calibration: {:.2f} dB (what "
      "the camera and the model allow)\n",
      s["truth_geometry"]["held_out_psnr_db"].get<double>());
  fmt::print("  renders         PSNR against the truth copy's, registered:");
  for (const auto& r : s["renders"])
    fmt::print(" {} {} {:.1f} dB", r["view"].get<std::string>(), r["angle"].get<std::string>(),
               r["psnr_db"].get<double>());
  fmt::print(
      "\n                  pixels standing out more than the truth copy's most isolated one:");
  for (const auto& r : s["renders"])
    fmt::print(" {} {} {}", r["view"].get<std::string>(), r["angle"].get<std::string>(),
               r["isolated_above_truth"].get<size_t>());
  fmt::print("\n");
  fmt::print("  digital copy    {} bytes, {:.2f} bytes a texel -> {}\n",
             s["copy_bytes"].get<size_t>(), s["copy_bytes_per_texel"].get<double>(), copy.string());
  fmt::print("  time            scan {:.0f} s", scan_seconds);
  for (const auto& [name, seconds] : processed.stage_seconds)
    fmt::print(", {} {:.1f} s", name, seconds);
  fmt::print("; {:.0f} s in all\n", s["seconds"]["total"].get<double>());
  fmt::print("  figure          {} (a photograph, the flat textured plane, the hybrid render)\n",
             figure.string());
  fmt::print("  summary         {}\n", summary_file);
}

// The rig's calibration plans as sessions, and the calibration made from them.
Result<DemoCalibration> CalibrateFromItsPlans(const daemon::DaemonConfig& config,
                                              const daemon::SessionOptions& options,
                                              const fs::path& out, const DemoPeers& peers) {
  return CalibrateDemoRig(config, options, out / "calibration", peers.world);
}

int RunDemo(const DemoArgs& a) {
  auto log = Logger("demo");
  const auto t0 = Clock::now();
  const fs::path rig_file = fs::absolute(
      a.rig.empty() ? daemon::DefaultConfigPath().parent_path() / "sim-rig.yaml" : fs::path(a.rig));
  auto rig = sim::LoadSimRig(rig_file);
  if (!rig) return Fail(rig.error().message());
  const fs::path out = a.out, session = out / "session";
  std::error_code ec;
  fs::remove_all(session, ec);
  fs::create_directories(out, ec);

  auto peers = StartPeers(rig_file, *rig);
  if (!peers) return Fail(peers.error().message());
  auto config = DemoConfig(rig_file, *rig, peers->camera->device_id(), peers->arm->port(), a);
  if (!config) return Fail(config.error().message());
  daemon::SessionOptions options{session, false, "<toile demo>"};
  options.worlds = peers->worlds;
  std::optional<DemoCalibration> calibrated;
  if (!a.truth_calibration) {
    auto rig_calibration = CalibrateFromItsPlans(*config, options, out, *peers);
    if (!rig_calibration) return Fail(rig_calibration.error().message());
    calibrated = std::move(*rig_calibration);
    config->calibration = calibrated->file.string();
  }
  const auto scan_start = Clock::now();
  auto report = RunSessionShowingProgress(*config, options, "geometry and reflectance scan");
  if (!report) return Fail(report.error().message());
  const double scan_seconds = Seconds(scan_start);

  // The simulator's truth, which the summary scores against (and its exact calibration, which
  // processing uses with --truth-calibration).
  if (auto ok = sim::WriteSessionTruth(*peers->world, session); !ok)
    return Fail(ok.error().message());
  peers->arm->Shutdown();
  peers->camera.reset();

  auto calibration = daemon::SessionCalibration(*config, session);
  if (!calibration) return Fail(calibration.error().message());
  auto processed = ProcessShowingStages(session, *calibration, config->processing);
  if (!processed) return Fail(processed.error().message());
  const daemon::SessionProducts products = daemon::SessionProducts::Of(session);
  auto scores = ScoreAgainstTruth(session, products, processed->fusion.has_value());
  if (!scores) return Fail(scores.error().message());

  auto read = processing::ReadCopy(products.copy);
  if (!read) return Fail(read.error().message());
  const auto copy = std::make_shared<const processing::DigitalCopy>(std::move(*read));
  auto recording = ReadRecording(session);
  if (!recording) return Fail(recording.error().message());
  const fs::path figure = out / "figure1.png";
  if (auto ok = WriteFigureOne(figure, *recording, products.copy); !ok)
    return Fail(ok.error().message());
  fs::path render_figures;
  if (a.figures) {
    render_figures = out / "figures" / "render";
    fs::create_directories(render_figures, ec);
  }
  // The copy registered onto the truth's copy: the truth's canvas frame from its camera's, the
  // similarity that takes the scan onto the truth, the copy in the calibrated camera's frame.
  const daemon::TrueGeometry truth_geometry = daemon::TrueGeometryOf(peers->world->renderer());
  const Eigen::Matrix4d truth_copy_from_copy =
      truth_geometry.heightfield.canvas_from_camera.matrix() *
      scores->copy_heightfield.truth_from_map * scores->camera_from_copy;
  auto renders = RendersAgainstTruth(copy, session / "truth", out / "truth-copy", render_figures,
                                     truth_copy_from_copy);
  if (!renders) return Fail(renders.error().message());
  auto on_truth =
      FitOnTheTruth(*recording, *peers->world, truth_geometry, config->processing.reflectance);
  if (!on_truth) return Fail(on_truth.error().message());

  nlohmann::json summary =
      DemoSummary(rig_file, report->events, *scores, *processed, copy->boxes.size(), calibrated,
                  *renders, scan_seconds, *on_truth);
  summary["seconds"]["total"] = Seconds(t0);
  const std::string summary_file = a.summary.empty() ? (out / "summary.json").string() : a.summary;
  if (auto ok = WriteFileAtomic(summary_file, summary.dump(2) + "\n"); !ok)
    return Fail(ok.error().message());
  PrintSummary(summary, *processed, products.copy, figure, summary_file);
  log->info("demo done in {:.0f} s", Seconds(t0));
  return 0;
}

}  // namespace

void AddDemoCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<DemoArgs>();
  auto* demo = app.add_subcommand(
      "demo", "the main job on the simulated rig, through Aravis' fake camera and a Modbus arm");
  demo->add_option("--rig", args->rig,
                   "the simulated rig (default: sim-rig.yaml of the embedded "
                   "default)")
      ->check(CLI::ExistingFile);
  demo->add_option("--out", args->out, "where the session, the copy and the figure go")
      ->capture_default_str();
  demo->add_option("--summary", args->summary, "the summary as JSON (default OUT/summary.json)");
  demo->add_option("--holdout", args->holdout, "hold out every N-th lamp position and score it")
      ->capture_default_str();
  demo->add_flag("--truth-calibration", args->truth_calibration,
                 "process with the simulator's exact calibration instead of calibrating the rig "
                 "from its own calibration plans first (quicker: the stages' figures)");
  demo->add_flag("--figures", args->figures,
                 "PNG pictures of every processing stage (OUT/session/products/figures/)");
  demo->footer("Example: toile demo --out build/demo   (make demo)\n");
  demo->callback([args, &exit_code] { exit_code = RunDemo(*args); });
}

}  // namespace toile::cli
