#include "poseservo/geometry/primitives.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numbers>
#include <random>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

namespace {

using Vec2 = Eigen::Vector2f;
using Vec3 = Eigen::Vector3f;

// Appends one vertex; returns its index.
struct MeshBuilder {
  std::vector<Vec3> p, n;
  std::vector<Vec2> uv;
  std::vector<std::array<std::uint32_t, 3>> f;
  std::uint32_t vertex(const Vec3& position, const Vec3& normal, const Vec2& texcoord) {
    p.push_back(position);
    n.push_back(normal);
    uv.push_back(texcoord);
    return std::uint32_t(p.size() - 1);
  }
  void triangle(std::uint32_t a, std::uint32_t b, std::uint32_t c) { f.push_back({a, b, c}); }
  TriangleMesh build(std::string name) const {
    TriangleMesh mesh;
    mesh.name = std::move(name);
    const auto count = Eigen::Index(p.size());
    mesh.vertices.resize(3, count);
    mesh.normals.resize(3, count);
    mesh.uvs.resize(2, count);
    for (Eigen::Index i = 0; i < count; ++i) {
      mesh.vertices.col(i) = p[std::size_t(i)];
      mesh.normals.col(i) = n[std::size_t(i)].normalized();
      mesh.uvs.col(i) = uv[std::size_t(i)];
    }
    mesh.faces.resize(3, Eigen::Index(f.size()));
    for (std::size_t i = 0; i < f.size(); ++i) mesh.faces.col(Eigen::Index(i)) << f[i][0], f[i][1], f[i][2];
    return mesh;
  }
};

// Portable uniform numbers from a fixed engine (std distributions differ between libraries).
struct Random {
  std::mt19937 engine;
  explicit Random(int seed) : engine(std::uint32_t(seed)) {}
  double uniform(double lo = 0.0, double hi = 1.0) {
    return lo + (hi - lo) * double(engine() >> 8) * (1.0 / 16777216.0);
  }
  int integer(int lo, int hi) { return lo + int(engine() % std::uint32_t(hi - lo + 1)); }
};

cv::Scalar bgr(const Eigen::Vector3d& rgb) { return cv::Scalar(255 * rgb[2], 255 * rgb[1], 255 * rgb[0]); }

}  // namespace

TriangleMesh makeBox(const Eigen::Vector3f& size) {
  require(size.allFinite() && (size.array() > 0.f).all(), "makeBox: sizes must be positive, got ",
          size.transpose());
  MeshBuilder b;
  const Vec3 h = 0.5f * size;
  // Face normal, in-face axes u, v with u x v = normal, and the atlas cell (column, row).
  const std::array<std::array<Vec3, 3>, 6> frames{{{Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ()},
                                                   {-Vec3::UnitX(), -Vec3::UnitY(), Vec3::UnitZ()},
                                                   {Vec3::UnitY(), -Vec3::UnitX(), Vec3::UnitZ()},
                                                   {-Vec3::UnitY(), Vec3::UnitX(), Vec3::UnitZ()},
                                                   {Vec3::UnitZ(), Vec3::UnitX(), Vec3::UnitY()},
                                                   {-Vec3::UnitZ(), Vec3::UnitX(), -Vec3::UnitY()}}};
  for (int face = 0; face < 6; ++face) {
    const auto& [normal, u, v] = frames[std::size_t(face)];
    const Vec3 center = normal.cwiseProduct(h);
    const float hu = u.cwiseAbs().dot(h), hv = v.cwiseAbs().dot(h);
    const float col = float(face % 3), row = float(face / 3);
    std::uint32_t idx[4];
    const float su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
    for (int k = 0; k < 4; ++k) {
      const Vec2 uv((col + 0.5f * (su[k] + 1.f)) / 3.f, (row + 0.5f * (sv[k] + 1.f)) / 2.f);
      idx[k] = b.vertex(center + su[k] * hu * u + sv[k] * hv * v, normal, uv);
    }
    b.triangle(idx[0], idx[1], idx[2]);
    b.triangle(idx[0], idx[2], idx[3]);
  }
  return b.build("box");
}

TriangleMesh makeLathe(const std::vector<Eigen::Vector2f>& profile, int segments, float crease_deg) {
  require(profile.size() >= 2, "makeLathe: the profile needs at least 2 points");
  require(segments >= 3, "makeLathe: segments must be >= 3, got ", segments);
  for (const auto& q : profile) require(q.allFinite() && q.x() >= 0.f, "makeLathe: radii must be >= 0");
  // Normal of each profile segment in the (r, z) plane, pointing outwards.
  std::vector<Vec2> seg_normal;
  std::vector<float> arc{0.f};
  for (std::size_t k = 0; k + 1 < profile.size(); ++k) {
    const Vec2 d = profile[k + 1] - profile[k];
    seg_normal.push_back(d.norm() > 0.f ? Vec2(d.y(), -d.x()).normalized() : Vec2(1.f, 0.f));
    arc.push_back(arc.back() + d.norm());
  }
  const float cos_crease = std::cos(crease_deg * std::numbers::pi_v<float> / 180.f);
  // Normal at one end of a segment: smoothed with the neighbour segment unless the corner is sharp.
  const auto segment_count = std::ptrdiff_t(seg_normal.size());
  auto endNormal = [&](std::size_t segment, bool at_end) -> Vec2 {
    const std::ptrdiff_t other = std::ptrdiff_t(segment) + (at_end ? 1 : -1);
    if (other < 0 || other >= segment_count) return seg_normal[segment];
    const Vec2& n_other = seg_normal[std::size_t(other)];
    if (seg_normal[segment].dot(n_other) < cos_crease) return seg_normal[segment];
    return (seg_normal[segment] + n_other).normalized();
  };
  MeshBuilder b;
  const float total = std::max(arc.back(), 1e-9f);
  for (std::size_t k = 0; k + 1 < profile.size(); ++k) {
    std::uint32_t first[2];
    for (int end = 0; end < 2; ++end) {
      const std::size_t point = k + std::size_t(end);
      const Vec2 q = profile[point], nrz = endNormal(k, end == 1);
      first[end] = std::uint32_t(b.p.size());
      for (int j = 0; j <= segments; ++j) {
        const float phi = 2.f * std::numbers::pi_v<float> * float(j) / float(segments);
        const float c = std::cos(phi), s = std::sin(phi);
        b.vertex(Vec3(q.x() * c, q.x() * s, q.y()), Vec3(nrz.x() * c, nrz.x() * s, nrz.y()),
                 Vec2(float(j) / float(segments), arc[point] / total));
      }
    }
    if (profile[k] == profile[k + 1]) continue;
    for (int j = 0; j < segments; ++j) {
      const std::uint32_t a = first[0] + std::uint32_t(j), bb = a + 1;
      const std::uint32_t d = first[1] + std::uint32_t(j), c = d + 1;
      // Skip the triangle that collapses onto the axis.
      if (profile[k].x() > 0.f) b.triangle(a, bb, c);
      if (profile[k + 1].x() > 0.f) b.triangle(a, c, d);
    }
  }
  return b.build("lathe");
}

TriangleMesh makeCylinder(float radius, float height, int segments) {
  require(radius > 0.f && height > 0.f, "makeCylinder: radius and height must be positive");
  const float h = 0.5f * height;
  TriangleMesh mesh = makeLathe({{0.f, -h}, {radius, -h}, {radius, h}, {0.f, h}}, segments);
  mesh.name = "cylinder";
  return mesh;
}

TriangleMesh makeBottle(float radius, float height, int segments) {
  require(radius > 0.f && height > 0.f, "makeBottle: radius and height must be positive");
  const float r = radius, z0 = -0.5f * height, H = height;
  std::vector<Eigen::Vector2f> profile{{0.f, z0}, {0.92f * r, z0}, {r, z0 + 0.02f * H}};
  profile.push_back({r, z0 + 0.58f * H});
  for (int k = 1; k <= 8; ++k) {  // quarter-round shoulder down to the neck
    const float a = float(k) / 8.f * std::numbers::pi_v<float> / 2.f;
    const float neck = 0.38f * r;
    profile.push_back({neck + (r - neck) * std::cos(a), z0 + 0.58f * H + 0.2f * H * std::sin(a)});
  }
  profile.push_back({0.38f * r, z0 + 0.88f * H});
  profile.push_back({0.44f * r, z0 + 0.88f * H});  // cap
  profile.push_back({0.44f * r, z0 + H});
  profile.push_back({0.f, z0 + H});
  TriangleMesh mesh = makeLathe(profile, segments);
  mesh.name = "bottle";
  return mesh;
}

TriangleMesh makeSphere(float radius, int rings, int segments) {
  require(radius > 0.f && rings >= 2 && segments >= 3, "makeSphere: bad radius or tessellation");
  std::vector<Eigen::Vector2f> profile;
  for (int i = 0; i <= rings; ++i) {
    const float theta = std::numbers::pi_v<float> * float(i) / float(rings);
    const float r = (i == 0 || i == rings) ? 0.f : std::max(0.f, radius * std::sin(theta));
    profile.push_back({r, -radius * std::cos(theta)});
  }
  TriangleMesh mesh = makeLathe(profile, segments, 90.f);
  // Exact normals of the sphere rather than averaged segment normals.
  for (Eigen::Index v = 0; v < mesh.vertices.cols(); ++v)
    mesh.normals.col(v) = mesh.vertices.col(v).normalized();
  mesh.name = "sphere";
  return mesh;
}

TriangleMesh makePlane(float size_x, float size_y) {
  require(size_x > 0.f && size_y > 0.f, "makePlane: sizes must be positive");
  MeshBuilder b;
  const float hx = 0.5f * size_x, hy = 0.5f * size_y;
  const auto a = b.vertex({-hx, -hy, 0.f}, Vec3::UnitZ(), {0.f, 0.f});
  const auto c = b.vertex({hx, -hy, 0.f}, Vec3::UnitZ(), {1.f, 0.f});
  const auto d = b.vertex({hx, hy, 0.f}, Vec3::UnitZ(), {1.f, 1.f});
  const auto e = b.vertex({-hx, hy, 0.f}, Vec3::UnitZ(), {0.f, 1.f});
  b.triangle(a, c, d);
  b.triangle(a, d, e);
  return b.build("plane");
}

void readConfig(ConfigMap& map, TextureConfig& c) {
  map.field("pattern", c.pattern)
      .field("size", c.size)
      .field("seed", c.seed)
      .field("base_color", c.base_color)
      .field("cells", c.cells)
      .field("text", c.text);
}

cv::Mat makeTexture(const TextureConfig& c) {
  require(c.size >= 8 && c.size <= 8192, "texture size must be in [8, 8192], got ", c.size);
  require(c.cells >= 1, "texture cells must be >= 1, got ", c.cells);
  const Eigen::Vector3d base(c.base_color[0], c.base_color[1], c.base_color[2]);
  cv::Mat image(c.size, c.size, CV_8UC3, bgr(base));
  Random rng(c.seed);
  auto randomColor = [&]() {
    return Eigen::Vector3d(rng.uniform(0.05, 1), rng.uniform(0.05, 1), rng.uniform(0.05, 1));
  };
  const int cell = std::max(1, c.size / c.cells);
  if (c.pattern == "checker") {
    const Eigen::Vector3d other = randomColor();
    for (int i = 0; i < c.cells; ++i)
      for (int j = 0; j < c.cells; ++j)
        if ((i + j) % 2)
          cv::rectangle(image, cv::Rect(j * cell, i * cell, cell, cell), bgr(other), cv::FILLED);
  } else if (c.pattern == "wood") {  // bands of the base colour, lighter and darker
    for (int i = 0; i < c.size;) {
      const int band = rng.integer(2, std::max(3, 2 * cell));
      const Eigen::Vector3d shade = base * rng.uniform(0.7, 1.15);
      cv::rectangle(image, cv::Rect(0, i, c.size, band), bgr(shade.cwiseMin(1.0)), cv::FILLED);
      i += band;
    }
  } else if (c.pattern == "stripes") {
    for (int i = 0; i < c.cells; ++i)
      if (i % 2) cv::rectangle(image, cv::Rect(0, i * cell, c.size, cell), bgr(randomColor()), cv::FILLED);
  } else if (c.pattern == "blobs") {
    const int count = c.cells * c.cells;
    for (int k = 0; k < count; ++k) {
      const cv::Point center(rng.integer(0, c.size - 1), rng.integer(0, c.size - 1));
      const int radius = rng.integer(cell / 6 + 1, cell / 2 + 2);
      if (k % 3 == 0)
        cv::rectangle(image, cv::Rect(center.x - radius, center.y - radius / 2, 2 * radius, radius),
                      bgr(randomColor()), cv::FILLED, cv::LINE_AA);
      else
        cv::circle(image, center, radius, bgr(randomColor()), cv::FILLED, cv::LINE_AA);
    }
  } else if (c.pattern != "flat") {
    throw InvalidArgument("unknown texture pattern '" + c.pattern +
                          "' (expected blobs, checker, stripes, wood or flat)");
  }
  if (!c.text.empty()) {
    const double scale = c.size / 256.0;
    const int rows = 3;
    for (int r = 0; r < rows; ++r)
      cv::putText(image, c.text, cv::Point(int(0.05 * c.size), int((r + 0.6) * c.size / rows)),
                  cv::FONT_HERSHEY_DUPLEX, scale, cv::Scalar(20, 20, 20), std::max(1, int(2 * scale)),
                  cv::LINE_AA);
  }
  return image;
}

void readConfig(ConfigMap& map, ProceduralObjectConfig& c) {
  map.field("name", c.name)
      .required("shape", c.shape)
      .required("size", c.size)
      .field("segments", c.segments)
      .field("specular", c.specular)
      .field("texture", c.texture);
}

TriangleMesh makeProceduralObject(const ProceduralObjectConfig& c) {
  auto need = [&](std::size_t n, const char* meaning) {
    require(c.size.size() == n, "object '", c.name, "': shape '", c.shape, "' needs size ", meaning, " (", n,
            " numbers), got ", c.size.size());
    for (double s : c.size)
      require(std::isfinite(s) && s > 0.0, "object '", c.name, "': sizes must be positive");
  };
  TriangleMesh mesh;
  if (c.shape == "box") {
    need(3, "[x, y, z]");
    mesh = makeBox(Eigen::Vector3f(float(c.size[0]), float(c.size[1]), float(c.size[2])));
  } else if (c.shape == "cylinder") {
    need(2, "[radius, height]");
    mesh = makeCylinder(float(c.size[0]), float(c.size[1]), c.segments);
  } else if (c.shape == "bottle") {
    need(2, "[radius, height]");
    mesh = makeBottle(float(c.size[0]), float(c.size[1]), c.segments);
  } else if (c.shape == "sphere") {
    need(1, "[radius]");
    mesh = makeSphere(float(c.size[0]), std::max(8, c.segments / 2), c.segments);
  } else {
    throw InvalidArgument("object '" + c.name + "': unknown shape '" + c.shape +
                          "' (expected box, cylinder, bottle or sphere)");
  }
  mesh.name = c.name.empty() ? c.shape : c.name;
  mesh.material.specular = float(c.specular);
  mesh.material.diffuse =
      Eigen::Vector3d(c.texture.base_color[0], c.texture.base_color[1], c.texture.base_color[2])
          .cast<float>();
  if (c.texture.pattern != "flat" || !c.texture.text.empty()) mesh.material.texture = makeTexture(c.texture);
  return mesh;
}

std::vector<std::string> builtinObjectNames() {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(dataPath("objects")))
    if (entry.path().extension() == ".yaml") names.push_back(entry.path().stem().string());
  std::sort(names.begin(), names.end());
  return names;
}

TriangleMesh loadObject(const std::string& name_or_path, const MeshLoadOptions& options) {
  const std::filesystem::path path(name_or_path);
  const bool is_name = !path.has_extension() && !path.has_parent_path();
  const std::string spec = is_name ? dataPath("objects/" + name_or_path + ".yaml") : name_or_path;
  if (is_name || path.extension() == ".yaml" || path.extension() == ".yml") {
    auto config = loadConfig<ProceduralObjectConfig>(spec);
    if (config.name.empty()) config.name = std::filesystem::path(spec).stem().string();
    try {
      return makeProceduralObject(config);
    } catch (const InvalidArgument& e) {
      throw InputError(SourceLocation{spec, -1, "size"}, e.what());
    }
  }
  return loadMesh(name_or_path, options);
}

}  // namespace poseservo
