// The heightfield of a copy as a triangle mesh: binary PLY and glTF 2.0 binary (.glb).
#include <cmath>
#include <nlohmann/json.hpp>

#include "toile/core/files.h"
#include "toile/processing/colour_map.h"
#include "toile/processing/copy/digital_copy.h"

namespace toile::processing {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Mesh {
  int columns = 0, rows = 0;
  std::vector<float> positions;  // mm, xyz
  std::vector<float> normals;
  std::vector<uint8_t> colours;  // sRGB, rgb
  std::vector<uint32_t> indices;
};

// Every `step`-th texel (the last row and column always kept), two triangles per quad, split
// along the same diagonal as the renderer's mesh mode.
Result<Mesh> BuildMesh(const DigitalCopy& copy, int step) {
  if (step < 1) return MakeError(ErrorCode::kInvalidArgument, "step = {}: must be >= 1", step);
  const CopyManifest& m = copy.manifest;
  std::vector<int> is, js;
  for (int i = 0; i < m.width; i += step) is.push_back(i);
  if (is.back() != m.width - 1) is.push_back(m.width - 1);
  for (int j = 0; j < m.height; j += step) js.push_back(j);
  if (js.back() != m.height - 1) js.push_back(m.height - 1);
  Mesh mesh;
  mesh.columns = int(is.size());
  mesh.rows = int(js.size());
  const size_t n = is.size() * js.size();
  mesh.positions.reserve(3 * n);
  mesh.normals.reserve(3 * n);
  mesh.colours.reserve(3 * n);
  for (int j : js)
    for (int i : is) {
      const float nx = copy.geometry(i, j, 1), ny = copy.geometry(i, j, 2);
      const float pos[3] = {float(i * m.pitch_mm), float(j * m.pitch_mm), copy.geometry(i, j, 0)};
      const float nrm[3] = {nx, ny, std::sqrt(std::max(0.f, 1 - nx * nx - ny * ny))};
      mesh.positions.insert(mesh.positions.end(), pos, pos + 3);
      mesh.normals.insert(mesh.normals.end(), nrm, nrm + 3);
      for (int c = 0; c < 3; ++c)
        mesh.colours.push_back(uint8_t(std::lround(255 * SrgbEncode(copy.rho_d(i, j, c) * kPi))));
    }
  mesh.indices = GridTriangles(mesh.columns, mesh.rows);
  return mesh;
}

template <typename T>
void Append(std::vector<uint8_t>& out, const T& value) {
  const auto* p = reinterpret_cast<const uint8_t*>(&value);
  out.insert(out.end(), p, p + sizeof(T));
}

void AppendBytes(std::vector<uint8_t>& out, const void* data, size_t bytes) {
  const auto* p = static_cast<const uint8_t*>(data);
  out.insert(out.end(), p, p + bytes);
}

// A binary glTF: the header, the JSON chunk (padded with spaces) and the binary chunk (its
// length already a multiple of 4).
std::vector<uint8_t> Glb(const nlohmann::json& doc, const std::vector<uint8_t>& bin) {
  std::string text = doc.dump();
  while (text.size() % 4) text.push_back(' ');
  std::vector<uint8_t> out;
  Append(out, uint32_t(0x46546C67));  // "glTF"
  Append(out, uint32_t(2));
  Append(out, uint32_t(12 + 8 + text.size() + 8 + bin.size()));
  Append(out, uint32_t(text.size()));
  Append(out, uint32_t(0x4E4F534A));  // "JSON"
  AppendBytes(out, text.data(), text.size());
  Append(out, uint32_t(bin.size()));
  Append(out, uint32_t(0x004E4942));  // "BIN\0"
  AppendBytes(out, bin.data(), bin.size());
  return out;
}

}  // namespace

std::vector<uint32_t> GridTriangles(int columns, int rows) {
  std::vector<uint32_t> indices;
  indices.reserve(6 * size_t(std::max(columns - 1, 0)) * size_t(std::max(rows - 1, 0)));
  for (int j = 0; j + 1 < rows; ++j)
    for (int i = 0; i + 1 < columns; ++i) {
      const uint32_t a = uint32_t(j * columns + i), b = a + 1, d = a + uint32_t(columns), e = d + 1;
      for (uint32_t v : {a, b, e, a, e, d}) indices.push_back(v);
    }
  return indices;
}

Status WriteCopyPly(const std::filesystem::path& path, const DigitalCopy& copy, int step) {
  TOILE_ASSIGN_OR_RETURN(Mesh mesh, BuildMesh(copy, step));
  const size_t vertices = mesh.positions.size() / 3, faces = mesh.indices.size() / 3;
  std::string header = fmt::format(
      "ply\nformat binary_little_endian 1.0\ncomment Toile digital copy: heights in mm, colour = "
      "albedo (rho_d * pi, sRGB)\ncomment pitch_mm {}\nelement vertex {}\nproperty float "
      "x\nproperty float y\n"
      "property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar "
      "red\n"
      "property uchar green\nproperty uchar blue\nelement face {}\nproperty list uchar uint "
      "vertex_indices\n"
      "end_header\n",
      copy.manifest.pitch_mm, vertices, faces);
  std::vector<uint8_t> out(header.begin(), header.end());
  out.reserve(out.size() + vertices * 27 + faces * 13);
  for (size_t v = 0; v < vertices; ++v) {
    AppendBytes(out, &mesh.positions[3 * v], 12);
    AppendBytes(out, &mesh.normals[3 * v], 12);
    AppendBytes(out, &mesh.colours[3 * v], 3);
  }
  for (size_t f = 0; f < faces; ++f) {
    out.push_back(3);
    AppendBytes(out, &mesh.indices[3 * f], 12);
  }
  return WriteFileAtomic(path, out);
}

Status WriteCopyGltf(const std::filesystem::path& path, const DigitalCopy& copy, int step) {
  TOILE_ASSIGN_OR_RETURN(Mesh mesh, BuildMesh(copy, step));
  const size_t vertices = mesh.positions.size() / 3;
  // glTF is in metres.
  std::vector<float> metres(mesh.positions.size());
  float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
  for (size_t k = 0; k < metres.size(); ++k) {
    metres[k] = mesh.positions[k] * 1e-3f;
    lo[k % 3] = std::min(lo[k % 3], metres[k]);
    hi[k % 3] = std::max(hi[k % 3], metres[k]);
  }
  // One buffer: positions, normals, colours (padded to 4 bytes), indices.
  std::vector<uint8_t> bin;
  const size_t positions_at = 0;
  AppendBytes(bin, metres.data(), metres.size() * 4);
  const size_t normals_at = bin.size();
  AppendBytes(bin, mesh.normals.data(), mesh.normals.size() * 4);
  const size_t colours_at = bin.size();
  // glTF's COLOR_0 is linear: the albedo itself, as floats.
  for (uint8_t c : mesh.colours) Append(bin, float(SrgbDecode(c / 255.0)));
  const size_t indices_at = bin.size();
  AppendBytes(bin, mesh.indices.data(), mesh.indices.size() * 4);
  while (bin.size() % 4) bin.push_back(0);

  using nlohmann::json;
  const json doc = {
      {"asset", {{"version", "2.0"}, {"generator", "toile export-mesh"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", "painting"}}}},
      {"meshes",
       {{{"name", "heightfield"},
         {"primitives",
          {{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}, {"COLOR_0", 2}}},
            {"indices", 3},
            {"material", 0},
            {"mode", 4}}}}}}},
      {"materials",
       {{{"name", "albedo"},
         {"pbrMetallicRoughness", {{"metallicFactor", 0.0}, {"roughnessFactor", 0.8}}}}}},
      {"buffers", {{{"byteLength", bin.size()}}}},
      {"bufferViews",
       {{{"buffer", 0},
         {"byteOffset", positions_at},
         {"byteLength", metres.size() * 4},
         {"target", 34962}},
        {{"buffer", 0},
         {"byteOffset", normals_at},
         {"byteLength", mesh.normals.size() * 4},
         {"target", 34962}},
        {{"buffer", 0},
         {"byteOffset", colours_at},
         {"byteLength", vertices * 12},
         {"target", 34962}},
        {{"buffer", 0},
         {"byteOffset", indices_at},
         {"byteLength", mesh.indices.size() * 4},
         {"target", 34963}}}},
      {"accessors",
       {{{"bufferView", 0},
         {"componentType", 5126},
         {"count", vertices},
         {"type", "VEC3"},
         {"min", {lo[0], lo[1], lo[2]}},
         {"max", {hi[0], hi[1], hi[2]}}},
        {{"bufferView", 1}, {"componentType", 5126}, {"count", vertices}, {"type", "VEC3"}},
        {{"bufferView", 2}, {"componentType", 5126}, {"count", vertices}, {"type", "VEC3"}},
        {{"bufferView", 3},
         {"componentType", 5125},
         {"count", mesh.indices.size()},
         {"type", "SCALAR"}}}}};
  return WriteFileAtomic(path, Glb(doc, bin));
}

}  // namespace toile::processing
