// toile copy, export-mesh, export-web, render, bench-render: the digital copy and the hybrid
// renderer.
#include <iterator>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/daemon/stages.h"
#include "toile/processing/copy/digital_copy.h"
#include "toile/processing/heightfield/heightfield.h"
#include "toile/processing/reflectance/reflectance.h"
#include "toile/render/renderer.h"
#include "toile/render/viewer.h"
#include "toile/render/web_export.h"

namespace toile::cli {
namespace {

struct CopyArgs {
  std::string truth, heightfield, reflectance, out;
  std::optional<double> delta0;
  std::optional<int> cell;
};

int RunCopy(const CopyArgs& args) {
  if (auto ok = PrepareOutputDir(args.out, "--out"); !ok) return Fail(ok.error().message());
  processing::CopySources sources;
  processing::Heightfield heights;
  std::filesystem::path reflectance;
  if (!args.truth.empty()) {
    auto from = daemon::CopySourcesFromTruth(args.truth, heights);
    if (!from) return Fail(from.error().message());
    sources = std::move(*from);
    reflectance = args.truth;
  } else {
    if (args.heightfield.empty() || args.reflectance.empty())
      return Fail("give --truth DIR, or both --heightfield DIR and --reflectance DIR");
    auto from = daemon::CopySourcesFromHeightfield(args.heightfield, heights);
    if (!from) return Fail(from.error().message());
    sources = std::move(*from);
    reflectance = args.reflectance;
    const char* fit = processing::ReflectanceDirectory::kFit;
    if (std::error_code ec; !std::filesystem::exists(reflectance / fit, ec))
      return Fail(fmt::format("'{}' has no {}: give the directory toile fit wrote",
                              reflectance.string(), fit));
  }
  if (args.delta0) sources.relief.delta0 = *args.delta0;
  if (args.cell) sources.relief.cell_texels = *args.cell;
  sources.provenance["tool"] = "toile copy";
  auto summary = daemon::RunCopyStage(std::move(sources), reflectance, args.out);
  if (!summary) return Fail(summary.error().message());
  const processing::CopyWriteReport* report = &summary->written;
  for (const auto& f : report->files)
    fmt::print("{:>14} {:>6} {:>10} bytes\n", f.file, EnumToString(f.compression), f.bytes);
  fmt::print(
      "{} x {} texels, {} boxes, bump plane {:.3f} mm: {} bytes, {:.2f} bytes a texel\n-> {}\n",
      summary->width, summary->height, summary->boxes, summary->bump_plane_mm, report->total_bytes,
      report->bytes_per_texel, args.out);
  return 0;
}

struct ViewArgs {
  std::string copy, mode = "adaptive", backend = "cpu", view = "framed", angle = "front",
                    light = "135,45";
  double azimuth = 270;
  int width = 800, height = 600, supersampling = 3;
  std::optional<double> k;
  std::optional<std::string> ratio;
  bool show_boxes = false;
};

// What the view options say, parsed and validated against the copy they name.
struct Prepared {
  std::shared_ptr<const processing::DigitalCopy> copy;
  render::ViewSpec view;
  render::Light light;
  render::RenderOptions options;
  std::unique_ptr<render::Renderer> renderer;  // Prepare only
  render::Camera camera;                       // Prepare only
};

Result<Prepared> Parse(const ViewArgs& a) {
  Prepared p;
  TOILE_ASSIGN_OR_RETURN(auto copy, processing::ReadCopy(a.copy));
  p.copy = std::make_shared<const processing::DigitalCopy>(std::move(copy));
  TOILE_ASSIGN_OR_RETURN(p.options.mode, render::ParseMode(a.mode));
  TOILE_ASSIGN_OR_RETURN(p.view.distance, render::ParseDistance(a.view));
  TOILE_ASSIGN_OR_RETURN(p.view.angle_deg, render::ParseAngle(a.angle));
  p.view.azimuth_deg = a.azimuth;
  TOILE_RETURN_IF_ERROR(p.view.Validate());
  if (a.width < 16 || a.height < 16 || a.width > 8192 || a.height > 8192)
    return MakeError(ErrorCode::kInvalidArgument,
                     "--width {} --height {}: each must be in [16, 8192] pixels", a.width,
                     a.height);
  TOILE_ASSIGN_OR_RETURN(p.light, render::ParseLight(a.light));
  p.options.blend = p.copy->manifest.blend;
  if (a.k) p.options.blend.k = *a.k;
  if (a.ratio) {
    const auto r = EnumFromString<processing::BlendRatio>(*a.ratio);
    if (!r)
      return MakeError(ErrorCode::kInvalidArgument, "--ratio {}: must be one of {}", *a.ratio,
                       EnumChoices<processing::BlendRatio>());
    p.options.blend.r = *r;
  }
  p.options.supersampling = a.supersampling;
  p.options.show_boxes = a.show_boxes;
  TOILE_RETURN_IF_ERROR(p.options.Validate());
  return p;
}

// Parse, then the camera and the renderer.
Result<Prepared> Prepare(const ViewArgs& a) {
  TOILE_ASSIGN_OR_RETURN(Prepared p, Parse(a));
  TOILE_ASSIGN_OR_RETURN(auto backend, render::ParseBackend(a.backend));
  p.camera = render::MakeCamera(*p.copy, p.view, a.width, a.height);
  TOILE_ASSIGN_OR_RETURN(p.renderer, render::MakeRenderer(backend, p.copy));
  return p;
}

// The window draws with OpenGL always: it takes no --backend.
void AddViewOptions(CLI::App* c, ViewArgs& a, bool backend = true) {
  c->add_option("COPY", a.copy, "digital copy directory (toile copy)")->required();
  if (backend) {
    c->add_option("--backend", a.backend, "cpu (the reference) or gl (OpenGL 4.5 through EGL)")
        ->capture_default_str();
  }
  c->add_option("--view", a.view, "close, framed or far")->capture_default_str();
  c->add_option("--angle", a.angle, "front, intermediate, grazing or degrees from the normal")
      ->capture_default_str();
  c->add_option("--azimuth", a.azimuth, "side the camera stands on, degrees (270: below)")
      ->capture_default_str();
  c->add_option("--light", a.light, "AZ,EL of the lamp, degrees")->capture_default_str();
  c->add_option("--width", a.width, "image width, pixels")->capture_default_str();
  c->add_option("--height", a.height, "image height, pixels")->capture_default_str();
  c->add_option("--supersampling", a.supersampling, "s x s rays a pixel")->capture_default_str();
  c->add_option("--k", a.k, "the adaptive blend's sensitivity K (the copy's default)");
  c->add_option("--ratio", a.ratio,
                "what the blend's r measures: parallax or ib_over_ci (the copy's default)");
}

int RunRender(const ViewArgs& a, const std::string& out) {
  if (auto ok = PrepareOutputFile(out, "--out"); !ok) return Fail(ok.error().message());
  auto p = Prepare(a);
  if (!p) return Fail(p.error().message());
  auto frame = p->renderer->Render(p->camera, p->light, p->options);
  if (!frame) return Fail(frame.error().message());
  const Image<uint8_t> picture = render::ToPicture(*frame);
  if (auto ok = WriteImage(out, picture.view()); !ok) return Fail(ok.error().message());
  fmt::print("{} ({}), {} x {}: {} boxes drawn, {} opaque -> {}\n", a.mode, p->renderer->Name(),
             a.width, a.height, frame->boxes_drawn, frame->boxes_opaque, out);
  return 0;
}

// `copy` with its relief boxes classified again at `cell_texels` (Table 2's variants).
Result<std::shared_ptr<processing::DigitalCopy>> WithCells(const processing::DigitalCopy& copy,
                                                           const processing::Heightfield& hf,
                                                           int cell_texels) {
  processing::ReliefOptions relief = processing::CopyReliefDefaults();
  relief.delta0 = copy.manifest.delta0;
  relief.cell_texels = cell_texels;
  TOILE_ASSIGN_OR_RETURN(processing::Relief classified, processing::ClassifyRelief(hf, relief));
  auto variant = std::make_shared<processing::DigitalCopy>();
  variant->manifest = copy.manifest;
  variant->manifest.cell_texels = cell_texels;
  variant->geometry = copy.geometry.Clone();
  variant->rho_d = copy.rho_d.Clone();
  variant->rho_s = copy.rho_s.Clone();
  variant->lobe = copy.lobe.Clone();
  variant->boxes = std::move(classified.boxes);
  return variant;
}

// The paper's Tables 1 and 2: frames a second per mode and view, and the adaptive mode by box size,
// each with its PSNR against `mesh` on the same backend.
int RunBenchRender(ViewArgs a, int frames) {
  auto p = Prepare(a);
  if (!p) return Fail(p.error().message());
  const auto& copy = *p->copy;
  // The tables are printed whole at the end; a bar shows the cells measured meanwhile.
  std::string text;
  auto out = std::back_inserter(text);
  ProgressBar bar("measuring Tables 1 and 2", 6 * int(std::size(render::kAllModes)) + 5 * 3 * 2);
  int cells = 0;
  fmt::format_to(out,
                 "{}: {} x {} texels, {} boxes; {} x {} pixels, {} frames a cell (timed without "
                 "supersampling), PSNR with {} x {} rays a pixel\n",
                 p->renderer->Name(), copy.manifest.width, copy.manifest.height, copy.boxes.size(),
                 a.width, a.height, frames, a.supersampling, a.supersampling);
  auto cell = [&](render::Renderer& r, const processing::DigitalCopy& c, render::ViewDistance d,
                  double angle, render::RenderMode mode, const render::Frame* reference,
                  render::Frame* keep) -> Result<std::string> {
    render::ViewSpec v;
    v.distance = d;
    v.angle_deg = angle;
    v.azimuth_deg = a.azimuth;
    const render::Camera camera = render::MakeCamera(c, v, a.width, a.height);
    render::RenderOptions o = p->options;
    o.mode = mode;
    o.supersampling = 1;
    TOILE_ASSIGN_OR_RETURN(double seconds, r.TimeFrames(camera, p->light, o, frames));
    o.supersampling = a.supersampling;
    TOILE_ASSIGN_OR_RETURN(render::Frame frame, r.Render(camera, p->light, o));
    std::string value = fmt::format("{:7.1f} Hz", 1 / seconds);
    if (reference) value += fmt::format(" {:5.1f} dB", render::Psnr(frame, *reference));
    if (keep) *keep = std::move(frame);
    bar.Update(++cells, fmt::format("{} {}", render::DistanceName(d), render::ModeName(mode)));
    return value;
  };
  fmt::format_to(out, "\nTable 1: frames a second (PSNR against mesh)\n{:>16}", "");
  for (auto mode : render::kAllModes) fmt::format_to(out, " {:>18}", render::ModeName(mode));
  fmt::format_to(out, "\n");
  for (auto d :
       {render::ViewDistance::kClose, render::ViewDistance::kFramed, render::ViewDistance::kFar})
    for (double angle : {render::kGrazingDeg, 0.0}) {
      fmt::format_to(out, "{:>7} {:>8}", render::DistanceName(d), angle > 0 ? "grazing" : "front");
      render::Frame mesh;
      for (auto mode : render::kAllModes) {
        const bool is_mesh = mode == render::RenderMode::kMesh;
        auto measured = cell(*p->renderer, copy, d, angle, mode, is_mesh ? nullptr : &mesh,
                             is_mesh ? &mesh : nullptr);
        if (!measured) return Fail(bar, measured.error().message());
        fmt::format_to(out, " {:>18}", *measured);
      }
      fmt::format_to(out, "\n");
    }
  fmt::format_to(
      out,
      "\nTable 2: adaptive by box size, framed (frames a second, PSNR against mesh)\n{:>6} {:>6} "
      "{:>18} {:>18} {:>18}\n",
      "cell", "boxes", "front", "intermediate", "grazing");
  const processing::Heightfield hf = processing::CopyHeightfield(copy);
  for (int n : {5, 10, 20, 50, 100}) {
    auto variant = WithCells(copy, hf, n);
    if (!variant) return Fail(bar, variant.error().message());
    const std::shared_ptr<const processing::DigitalCopy> cells_copy = std::move(*variant);
    auto r = render::MakeRenderer(*render::ParseBackend(a.backend), cells_copy);
    if (!r) return Fail(bar, r.error().message());
    fmt::format_to(out, "{:>6} {:>6}", n, cells_copy->boxes.size());
    for (double angle : {0.0, render::kGrazingDeg / 2, render::kGrazingDeg}) {
      render::Frame mesh;
      auto m = cell(**r, *cells_copy, render::ViewDistance::kFramed, angle,
                    render::RenderMode::kMesh, nullptr, &mesh);
      auto measured = m ? cell(**r, *cells_copy, render::ViewDistance::kFramed, angle,
                               render::RenderMode::kAdaptive, &mesh, nullptr)
                        : m;
      if (!measured) return Fail(bar, measured.error().message());
      fmt::format_to(out, " {:>18}", *measured);
    }
    fmt::format_to(out, "\n");
  }
  bar.Finish();
  fmt::print("{}", text);
  return 0;
}

int RunView(const ViewArgs& a, double close_after_s, const std::string& screenshot,
            const std::string& display) {
  auto p = Parse(a);
  if (!p) return Fail(p.error().message());
  render::ViewerOptions o;
  o.width = a.width;
  o.height = a.height;
  o.view = p->view;
  o.light = p->light;
  o.render = p->options;
  o.close_after_s = close_after_s;
  o.screenshot = screenshot;
  o.display = display;
  if (auto ok = render::RunViewer(p->copy, o); !ok) return Fail(ok.error().message());
  return 0;
}

}  // namespace

namespace {

// toile copy: a digital copy from a heightfield and a reflectance fit, or from the truth.
void AddCopyCommand(CLI::App& app, int& exit_code) {
  auto* c = app.add_subcommand(
      "copy", "heightfield + reflectance (or the simulator's truth) -> a digital copy");
  auto a = std::make_shared<CopyArgs>();
  c->add_option("--truth", a->truth, "ground-truth directory of toile sim generate")
      ->check(CLI::ExistingDirectory);
  c->add_option("--heightfield", a->heightfield, "directory of toile heightfield")
      ->check(CLI::ExistingDirectory);
  c->add_option("--reflectance", a->reflectance, "directory of toile fit")
      ->check(CLI::ExistingDirectory);
  c->add_option("--out", a->out, "the copy's directory")->required();
  c->add_option("--delta0", a->delta0, "bump plane as a fraction of the maximum height (0.04)");
  c->add_option("--cell", a->cell, "box cell size in texels (20)");
  c->footer(
      "Example: toile copy --heightfield hf/ --reflectance fit/ --out copy/\n"
      "         toile copy --truth truth/ --out copy/");
  c->callback([a, &exit_code] { exit_code = RunCopy(*a); });
}

// toile export-mesh: the copy's heightfield as PLY (mm) and glTF (m).
void AddExportMeshCommand(CLI::App& app, int& exit_code) {
  auto* c = app.add_subcommand("export-mesh",
                               "a digital copy's heightfield as PLY and/or glTF 2.0 (.glb)");
  auto copy = std::make_shared<std::string>(), ply = std::make_shared<std::string>(),
       gltf = std::make_shared<std::string>();
  auto step = std::make_shared<int>(1);
  c->add_option("COPY", *copy, "digital copy directory")->required();
  c->add_option("--ply", *ply, "binary PLY to write (mm)");
  c->add_option("--gltf", *gltf, "glTF binary (.glb) to write (metres)");
  c->add_option("--step", *step, "keep every step-th texel")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  c->footer("Example: toile export-mesh copy/ --ply painting.ply --gltf painting.glb --step 2");
  c->callback([=, &exit_code] {
    auto loaded = processing::ReadCopy(*copy);
    if (!loaded) {
      exit_code = Fail(loaded.error().message());
      return;
    }
    if (ply->empty() && gltf->empty()) {
      exit_code = Fail("give --ply FILE and/or --gltf FILE");
      return;
    }
    const int columns = (loaded->manifest.width + *step - 1) / *step,
              rows = (loaded->manifest.height + *step - 1) / *step;
    auto written = [&](const std::string& file, const char* what) {
      std::error_code ec;
      const auto bytes = std::filesystem::file_size(file, ec);
      fmt::print("{}: a grid of {} x {} vertices (every {} texel(s)), {:.1f} MB -> {}\n", what,
                 columns, rows, *step, ec ? 0.0 : double(bytes) / 1e6, file);
    };
    if (!ply->empty()) {
      if (auto ok = processing::WriteCopyPly(*ply, *loaded, *step); !ok) {
        exit_code = Fail(ok.error().message());
        return;
      }
      written(*ply, "PLY (mm)");
    }
    if (!gltf->empty()) {
      if (auto ok = processing::WriteCopyGltf(*gltf, *loaded, *step); !ok) {
        exit_code = Fail(ok.error().message());
        return;
      }
      written(*gltf, "glTF (m)");
    }
    exit_code = 0;
  });
}

// toile export-web: IIIF tiles and manifest, and an OpenLIME BRDF layer, of a copy.
void AddExportWebCommand(CLI::App& app, int& exit_code) {
  auto* c = app.add_subcommand(
      "export-web",
      "a digital copy for the web: IIIF Image 3.0 (level 0) tiles of its colour and a IIIF "
      "Presentation 3 manifest, and its reflectance as an OpenLIME BRDF layer (Deep Zoom)");
  auto copy = std::make_shared<std::string>(), out = std::make_shared<std::string>(),
       light = std::make_shared<std::string>("135,45");
  auto o = std::make_shared<render::WebExportOptions>();
  c->add_option("COPY", *copy, "digital copy directory")->required();
  c->add_option("--out", *out, "directory to write (new or empty)")->required();
  c->add_option("--base-url", o->base_url, "where --out will be served: IIIF ids are absolute")
      ->capture_default_str();
  c->add_option("--label", o->label, "the manifest's label (default: the copy's size)");
  c->add_option("--light", *light, "AZ,EL of the colour's light, degrees")->capture_default_str();
  c->add_option("--iiif-tile", o->iiif_tile, "IIIF tile size")->capture_default_str();
  c->add_option("--deepzoom-tile", o->deepzoom_tile, "Deep Zoom tile size (1 pixel overlap)")
      ->capture_default_str();
  c->add_option("--jpeg-quality", o->jpeg_quality, "the IIIF tiles' JPEG quality")
      ->capture_default_str();
  c->footer(
      "Writes manifest.json, iiif/colour/ (info.json and tiles), openlime/ (brdf.json and four\n"
      "Deep Zoom pyramids) and export.json. docs/web-export.md has the layout.\n"
      "Example: toile export-web copy/ --out web/ --base-url https://museum.example/copies/p1");
  c->callback([=, &exit_code] {
    auto parsed = render::ParseLight(*light);
    if (!parsed) {
      exit_code = Fail(parsed.error().message());
      return;
    }
    o->light = *parsed;
    if (auto valid = o->Validate(); !valid) {
      exit_code = Fail(valid.error().message());
      return;
    }
    if (auto ok = PrepareOutputDir(*out, "--out"); !ok) {
      exit_code = Fail(ok.error().message());
      return;
    }
    auto loaded = processing::ReadCopy(*copy);
    if (!loaded) {
      exit_code = Fail(loaded.error().message());
      return;
    }
    auto r = render::ExportWeb(*loaded, *out, *o);
    if (!r) {
      exit_code = Fail(r.error().message());
      return;
    }
    fmt::print(
        "{} x {} px: {} IIIF files, {} Deep Zoom tiles, {:.1f} MB in {:.1f} s\n"
        "colour clipped at white on {:.2f} % of the texels; ks clipped on {:.2f} %, Ward alpha in "
        "[{:.3f}, {:.3f}] ({:.2f} % of the glossy texels clamped)\n-> {}\n",
        r->width, r->height, r->iiif_files, r->deepzoom_files, double(r->bytes) / 1e6, r->seconds,
        100 * r->colour_clipped, 100 * r->ks_clipped, r->alpha_limits[0], r->alpha_limits[1],
        100 * r->alpha_clamped, (std::filesystem::path(*out) / "manifest.json").string());
    exit_code = 0;
  });
}

// toile render: one picture of a copy.
void AddRenderCommand(CLI::App& app, int& exit_code) {
  auto* c = app.add_subcommand("render", "one picture of a digital copy");
  auto a = std::make_shared<ViewArgs>();
  auto out = std::make_shared<std::string>();
  AddViewOptions(c, *a);
  c->add_option("--mode", a->mode, "mesh, bump, relief, hybrid or adaptive")->capture_default_str();
  c->add_flag("--show-boxes", a->show_boxes,
              "tint the drawn boxes by their alpha (green 0, red 1)");
  c->add_option("-o,--out", *out, "PNG to write")->required();
  c->footer(
      "Example: toile render copy/ --mode adaptive --backend gl --view framed --angle grazing "
      "--light 135,45 -o grazing.png");
  c->callback([a, out, &exit_code] { exit_code = RunRender(*a, *out); });
}

// toile view: a window on a copy.
void AddViewCommand(CLI::App& app, int& exit_code) {
  auto* c = app.add_subcommand(
      "view", "a window on a digital copy: orbit, zoom, move the lamp, cycle the modes");
  auto a = std::make_shared<ViewArgs>();
  auto close_after = std::make_shared<double>(0);
  auto screenshot = std::make_shared<std::string>(), display = std::make_shared<std::string>();
  a->width = 1024;
  a->height = 768;
  AddViewOptions(c, *a, /*backend=*/false);
  c->add_option("--mode", a->mode, "the first mode (m cycles)")->capture_default_str();
  c->add_option("--screenshot", *screenshot, "PNG written by s and on closing");
  c->add_option("--close-after", *close_after, "close after this many seconds (0: never)");
  c->add_option("--display", *display, "X display (default $DISPLAY)");
  c->footer(
      "Left drag: orbit. Wheel: zoom. Right drag: the lamp. m: next mode. b: show the boxes and "
      "their\n"
      "alpha. s: screenshot. q or Escape: close.\n"
      "Example: toile view copy/ --view framed --angle 30 --screenshot view.png");
  c->callback([=, &exit_code] { exit_code = RunView(*a, *close_after, *screenshot, *display); });
}

// toile bench-render: the paper's Tables 1 and 2 for a copy.
void AddBenchRenderCommand(CLI::App& app, int& exit_code) {
  auto* c = app.add_subcommand("bench-render", "the paper's Tables 1 and 2 for a digital copy");
  auto a = std::make_shared<ViewArgs>();
  auto frames = std::make_shared<int>(10);
  a->backend = "gl";
  a->width = 640;
  a->height = 480;
  a->supersampling = 2;
  AddViewOptions(c, *a);
  c->add_option("--frames", *frames, "frames timed a cell")->capture_default_str();
  c->footer("Example: toile bench-render copy/ --backend gl --width 1024 --height 768");
  c->callback([a, frames, &exit_code] { exit_code = RunBenchRender(*a, std::max(1, *frames)); });
}
}  // namespace

void AddRenderCommands(CLI::App& app, int& exit_code) {
  AddCopyCommand(app, exit_code);
  AddExportMeshCommand(app, exit_code);
  AddExportWebCommand(app, exit_code);
  AddRenderCommand(app, exit_code);
  AddViewCommand(app, exit_code);
  AddBenchRenderCommand(app, exit_code);
}

}  // namespace toile::cli
