#include "poseservo/geometry/mesh.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <vector>

#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <Eigen/Geometry>
#include <assimp/Importer.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "ply_check.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/log.hpp"

namespace poseservo {

namespace fs = std::filesystem;

LengthUnit parseLengthUnit(std::string_view name) {
  if (name == "m" || name == "meter" || name == "metre") return LengthUnit::meter;
  if (name == "mm" || name == "millimeter" || name == "millimetre") return LengthUnit::millimeter;
  throw InvalidArgument(detail::concat("unknown length unit '", name, "' (expected 'm' or 'mm')"));
}

double metresPerUnit(LengthUnit unit) { return unit == LengthUnit::meter ? 1.0 : 1e-3; }

void readConfig(ConfigMap& map, MeshLoadOptions& options) {
  std::string unit = options.unit == LengthUnit::meter ? "m" : "mm";
  map.field("unit", unit)
      .field("recompute_normals", options.recompute_normals)
      .field("max_texture_size", options.max_texture_size);
  try {
    options.unit = parseLengthUnit(unit);
  } catch (const InvalidArgument& e) {
    map.fail("unit", e.what());
  }
}

namespace {

[[noreturn]] void fail(const std::string& file, const std::string& message) {
  throw InputError(SourceLocation{file, -1, {}}, message);
}

cv::Mat limitTextureSize(cv::Mat texture, int max_size) {
  if (max_size <= 0 || std::max(texture.cols, texture.rows) <= max_size) return texture;
  const double scale = double(max_size) / std::max(texture.cols, texture.rows);
  cv::Mat small;
  cv::resize(texture, small, cv::Size(), scale, scale, cv::INTER_AREA);
  return small;
}

// A diffuse texture referenced by `material`: embedded (GLB) or a file beside the mesh.
cv::Mat loadTexture(const aiScene& scene, const aiMaterial& material, const fs::path& mesh_dir,
                    const std::string& mesh_file) {
  aiString name;
  if (material.GetTexture(aiTextureType_DIFFUSE, 0, &name) != AI_SUCCESS) return {};
  if (const aiTexture* embedded = scene.GetEmbeddedTexture(name.C_Str())) {
    cv::Mat image;
    if (embedded->mHeight == 0) {
      const cv::Mat bytes(1, int(embedded->mWidth), CV_8UC1, embedded->pcData);
      image = cv::imdecode(bytes, cv::IMREAD_COLOR);
    } else {
      // aiTexel is b, g, r, a.
      const cv::Mat bgra(int(embedded->mHeight), int(embedded->mWidth), CV_8UC4, embedded->pcData);
      cv::cvtColor(bgra, image, cv::COLOR_BGRA2BGR);
    }
    if (image.empty()) log::warn(mesh_file, ": embedded texture '", name.C_Str(), "' could not be decoded");
    return image;
  }
  std::string relative = name.C_Str();
  std::replace(relative.begin(), relative.end(), '\\', '/');
  const fs::path path = mesh_dir / relative;
  std::error_code ec;
  cv::Mat image = fs::is_regular_file(path, ec) ? cv::imread(path.string(), cv::IMREAD_COLOR) : cv::Mat();
  if (image.empty())
    log::warn(mesh_file, ": texture '", path.string(), "' is missing or unreadable; using the flat colour");
  return image;
}

// BOP PLY models name their texture in a header comment that assimp does not read.
std::string plyTextureComment(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line) && line.rfind("end_header", 0) != 0) {
    const std::string key = "comment TextureFile ";
    if (line.rfind(key, 0) == 0) {
      std::string file = line.substr(key.size());
      while (!file.empty() && (file.back() == '\r' || file.back() == ' ')) file.pop_back();
      return file;
    }
  }
  return {};
}

/// OBJ material libraries (`mtllib`) that are not beside the mesh: assimp drops them without a
/// word and the mesh comes out grey; the caller warns, as for a missing texture.
std::vector<std::string> missingMaterialLibraries(const std::string& path) {
  std::vector<std::string> missing;
  std::ifstream in(path);
  std::string line;
  for (int line_no = 0; std::getline(in, line) && line_no < 100000; ++line_no) {
    if (line.rfind("mtllib", 0) != 0 || line.size() < 7 || !std::isspace(static_cast<unsigned char>(line[6])))
      continue;
    std::string name = line.substr(7);
    while (!name.empty() && std::isspace(static_cast<unsigned char>(name.back()))) name.pop_back();
    while (!name.empty() && std::isspace(static_cast<unsigned char>(name.front()))) name.erase(name.begin());
    std::error_code ec;
    if (!name.empty() && !fs::is_regular_file(fs::path(path).parent_path() / name, ec))
      missing.push_back(name);
  }
  return missing;
}

}  // namespace

namespace {
/// Every face of every mesh has at least one index and each names one of its mesh's vertices.
void checkImportedFaces(const aiScene& scene, const std::string& path) {
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh* sub = scene.mMeshes[m];
    if (sub == nullptr || (sub->mNumFaces > 0 && sub->mFaces == nullptr)) fail(path, "mesh without faces");
    for (unsigned f = 0; f < sub->mNumFaces; ++f) {
      const aiFace& face = sub->mFaces[f];
      if (face.mNumIndices == 0 || face.mIndices == nullptr)
        fail(path, detail::concat("face ", f, " has no vertex indices"));
      for (unsigned k = 0; k < face.mNumIndices; ++k)
        if (face.mIndices[k] >= sub->mNumVertices)
          fail(path,
               detail::concat("face ", f, " names vertex ", face.mIndices[k], " of ", sub->mNumVertices));
    }
  }
}

/// Reads the file with assimp into `importer`: first without post-processing, to check what the
/// file gave (assimp's steps assert, and abort the process, on faces without indices or indices
/// beyond the vertices: found by fuzz_ply), then triangulated and merged.
const aiScene& importScene(Assimp::Importer& importer, const std::string& path) {
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // Robot meshes (URDF) are Z-up Collada: keep the file's axes instead of turning them Y-up.
  importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, true);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_SortByPType |
                         aiProcess_PreTransformVertices | aiProcess_ValidateDataStructure;
  const aiScene* scene = importer.ReadFile(path, 0);
  if (scene == nullptr || scene->mRootNode == nullptr)
    fail(path, detail::concat("cannot read mesh: ", importer.GetErrorString()));
  checkImportedFaces(*scene, path);
  scene = importer.ApplyPostProcessing(flags);
  if (scene == nullptr || scene->mRootNode == nullptr)
    fail(path, detail::concat("cannot read mesh: ", importer.GetErrorString()));
  return *scene;
}

bool isTriangleMesh(const aiMesh& sub) { return (sub.mPrimitiveTypes & aiPrimitiveType_TRIANGLE) != 0; }

/// What the triangle meshes of a scene hold together: their sizes, and which attributes all or
/// any of them carry.
struct SceneContents {
  std::size_t vertex_count = 0, face_count = 0;
  int first_material = -1;     ///< of the first triangle mesh
  int textured_material = -1;  ///< the first material with a diffuse texture on a mesh with UVs
  bool all_have_normals = true, all_have_uvs = true, any_colors = false, mixed_materials = false;
};

SceneContents surveyScene(const aiScene& scene) {
  SceneContents c;
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh& sub = *scene.mMeshes[m];
    if (!isTriangleMesh(sub)) continue;
    c.vertex_count += sub.mNumVertices;
    c.face_count += sub.mNumFaces;
    c.all_have_normals &= sub.HasNormals();
    c.all_have_uvs &= sub.HasTextureCoords(0);
    c.any_colors |= sub.HasVertexColors(0);
    if (c.first_material < 0) c.first_material = int(sub.mMaterialIndex);
    c.mixed_materials |= int(sub.mMaterialIndex) != c.first_material;
    if (c.textured_material < 0 && sub.HasTextureCoords(0) && sub.mMaterialIndex < scene.mNumMaterials &&
        scene.mMaterials[sub.mMaterialIndex]->GetTextureCount(aiTextureType_DIFFUSE) > 0)
      c.textured_material = int(sub.mMaterialIndex);
  }
  return c;
}

/// The diffuse colour of a material, or `fallback` when it has none.
Eigen::Vector3f diffuseOf(const aiScene& scene, unsigned material_index, const Eigen::Vector3f& fallback) {
  Eigen::Vector3f color = fallback;
  if (material_index < scene.mNumMaterials) {
    aiColor3D c;
    if (scene.mMaterials[material_index]->Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS)
      color << c.r, c.g, c.b;
  }
  return color;
}

/// The mesh's texture (a material's, else a PLY "TextureFile" comment's) and flat colour; returns
/// whether the mesh is textured (a texture, and UVs on every triangle mesh).
bool loadMaterial(TriangleMesh& mesh, const aiScene& scene, const SceneContents& contents,
                  const std::string& path, const MeshLoadOptions& options) {
  const fs::path dir = fs::path(path).parent_path();
  if (contents.textured_material >= 0) {
    mesh.material.texture = loadTexture(scene, *scene.mMaterials[contents.textured_material], dir, path);
  } else if (contents.all_have_uvs) {
    const std::string ply_texture = plyTextureComment(path);
    if (!ply_texture.empty()) {
      std::error_code ec;
      if (fs::is_regular_file(dir / ply_texture, ec))
        mesh.material.texture = cv::imread((dir / ply_texture).string(), cv::IMREAD_COLOR);
      if (mesh.material.texture.empty())
        log::warn(path, ": texture '", (dir / ply_texture).string(),
                  "' is missing or unreadable; using the flat colour");
    }
  }
  mesh.material.texture = limitTextureSize(mesh.material.texture, options.max_texture_size);
  const bool textured = !mesh.material.texture.empty() && contents.all_have_uvs;
  if (!textured) mesh.material.texture.release();
  if (contents.first_material >= 0)
    mesh.material.diffuse = diffuseOf(scene, unsigned(contents.first_material), mesh.material.diffuse);
  return textured;
}

/// Copies the triangle meshes' vertices (scaled to metres), normals, UVs, colours and faces into
/// `mesh`, whose arrays are sized for them (an empty array: that attribute is not copied).
void copyTriangleMeshes(TriangleMesh& mesh, const aiScene& scene, float scale, const Eigen::Vector3f& diffuse,
                        const std::string& path) {
  const bool textured = mesh.uvs.cols() > 0, bake_colors = mesh.colors.cols() > 0;
  Eigen::Index v0 = 0, f = 0;
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh& sub = *scene.mMeshes[m];
    if (!isTriangleMesh(sub)) continue;
    const Eigen::Vector3f flat = diffuseOf(scene, sub.mMaterialIndex, diffuse);
    for (unsigned i = 0; i < sub.mNumVertices; ++i) {
      const Eigen::Index v = v0 + i;
      const aiVector3D& p = sub.mVertices[i];
      mesh.vertices.col(v) << scale * p.x, scale * p.y, scale * p.z;
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
        throw InputError(SourceLocation{path, -1, detail::concat("vertex ", v)},
                         detail::concat("non-finite vertex (", p.x, ", ", p.y, ", ", p.z, ")"));
      if (mesh.normals.cols() > 0) {
        const aiVector3D& n = sub.mNormals[i];
        mesh.normals.col(v) << n.x, n.y, n.z;
      }
      if (textured) mesh.uvs.col(v) << sub.mTextureCoords[0][i].x, sub.mTextureCoords[0][i].y;
      if (bake_colors) {
        if (sub.HasVertexColors(0)) {
          const aiColor4D& c = sub.mColors[0][i];
          mesh.colors.col(v) << c.r, c.g, c.b;
        } else {
          mesh.colors.col(v) = flat;
        }
      }
    }
    for (unsigned i = 0; i < sub.mNumFaces; ++i) {
      const aiFace& face = sub.mFaces[i];
      if (face.mNumIndices != 3) continue;  // SortByPType leaves only triangles here
      mesh.faces.col(f++) << std::uint32_t(v0 + face.mIndices[0]), std::uint32_t(v0 + face.mIndices[1]),
          std::uint32_t(v0 + face.mIndices[2]);
    }
    v0 += sub.mNumVertices;
  }
  mesh.faces.conservativeResize(3, f);
}

/// Unit normals: the file's, normalised, or computed from the faces when it has none or any is
/// zero or not finite (files carry unnormalised or zero normals surprisingly often).
void normalizeOrComputeNormals(TriangleMesh& mesh) {
  if (mesh.normals.cols() == 0) {
    computeVertexNormals(mesh);
    return;
  }
  for (Eigen::Index v = 0; v < mesh.normals.cols(); ++v) {
    const float n = mesh.normals.col(v).norm();
    if (!(n > 1e-12f) || !std::isfinite(n)) {
      computeVertexNormals(mesh);
      return;
    }
    mesh.normals.col(v) /= n;
  }
}
}  // namespace

TriangleMesh loadMesh(const std::string& path, const MeshLoadOptions& options) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) fail(path, "mesh file not found");
  geometry_detail::checkPlyFile(path);  // before assimp allocates what the file claims
  std::string extension = fs::path(path).extension().string();
  for (char& c : extension) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".obj")
    for (const std::string& library : missingMaterialLibraries(path))
      log::warn(path, ": material library '", library, "' (mtllib) is missing; the mesh has no materials");

  Assimp::Importer importer;
  const aiScene& scene = importScene(importer, path);
  const SceneContents contents = surveyScene(scene);
  if (contents.face_count == 0) fail(path, "mesh has no triangles");

  TriangleMesh mesh;
  mesh.name = fs::path(path).stem().string();
  const bool textured = loadMaterial(mesh, scene, contents, path, options);
  const bool bake_colors = !textured && (contents.any_colors || contents.mixed_materials);
  const auto n_vertices = Eigen::Index(contents.vertex_count);
  mesh.vertices.resize(3, n_vertices);
  if (contents.all_have_normals && !options.recompute_normals) mesh.normals.resize(3, n_vertices);
  if (textured) mesh.uvs.resize(2, n_vertices);
  if (bake_colors) mesh.colors.resize(3, n_vertices);
  mesh.faces.resize(3, Eigen::Index(contents.face_count));
  copyTriangleMeshes(mesh, scene, float(metresPerUnit(options.unit)), mesh.material.diffuse, path);
  if (mesh.faces.cols() == 0) fail(path, "mesh has no triangles");
  normalizeOrComputeNormals(mesh);
  validateMesh(mesh, path);
  return mesh;
}

void computeVertexNormals(TriangleMesh& mesh) {
  mesh.normals.setZero(3, mesh.vertices.cols());
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const auto a = mesh.vertices.col(mesh.faces(0, f)), b = mesh.vertices.col(mesh.faces(1, f)),
               c = mesh.vertices.col(mesh.faces(2, f));
    const Eigen::Vector3f area_normal = (b - a).cross(c - a);  // length = 2 x area
    for (int k = 0; k < 3; ++k) mesh.normals.col(mesh.faces(k, f)) += area_normal;
  }
  for (Eigen::Index v = 0; v < mesh.normals.cols(); ++v) {
    const float n = mesh.normals.col(v).norm();
    if (n > 0.f)
      mesh.normals.col(v) /= n;
    else
      mesh.normals.col(v) = Eigen::Vector3f::UnitZ();
  }
}

void validateMesh(const TriangleMesh& mesh, const std::string& source) {
  auto fail_at = [&](const std::string& field, const std::string& message) {
    throw InputError(SourceLocation{source, -1, field}, message);
  };
  const Eigen::Index n = mesh.vertices.cols();
  if (n == 0) fail_at("vertices", "mesh has no vertices");
  if (mesh.faces.cols() == 0) fail_at("faces", "mesh has no triangles");
  for (Eigen::Index v = 0; v < n; ++v)
    if (!mesh.vertices.col(v).allFinite()) fail_at(detail::concat("vertex ", v), "non-finite vertex");
  if (mesh.normals.cols() != n)
    fail_at("normals", detail::concat(mesh.normals.cols(), " normals for ", n, " vertices"));
  if (!mesh.normals.allFinite()) fail_at("normals", "non-finite normal");
  if (mesh.uvs.cols() != 0 && mesh.uvs.cols() != n)
    fail_at("uvs", detail::concat(mesh.uvs.cols(), " texture coordinates for ", n, " vertices"));
  if (mesh.uvs.cols() != 0 && !mesh.uvs.allFinite()) fail_at("uvs", "non-finite texture coordinate");
  if (mesh.colors.cols() != 0 && mesh.colors.cols() != n)
    fail_at("colors", detail::concat(mesh.colors.cols(), " colours for ", n, " vertices"));
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.faces(k, f) >= std::uint32_t(n))
        fail_at(detail::concat("face ", f), detail::concat("vertex index ", mesh.faces(k, f), " >= ", n));
  if (!mesh.material.texture.empty() && mesh.material.texture.type() != CV_8UC3)
    fail_at("texture", "texture must be an 8-bit 3-channel (BGR) image");
}

Aabb meshBounds(const TriangleMesh& mesh) {
  Aabb box;
  if (mesh.vertices.cols() == 0) return box;
  box.min = mesh.vertices.rowwise().minCoeff();
  box.max = mesh.vertices.rowwise().maxCoeff();
  return box;
}

double meshDiameter(const TriangleMesh& mesh) {
  const Eigen::Index n = mesh.vertices.cols();
  if (n < 2) return 0.0;
  const Eigen::Matrix3Xd p = mesh.vertices.cast<double>();
  const Eigen::Vector3d centroid = p.rowwise().mean();
  std::vector<std::pair<double, Eigen::Index>> by_radius(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) by_radius[std::size_t(i)] = {(p.col(i) - centroid).norm(), i};
  std::sort(by_radius.begin(), by_radius.end(), [](auto& a, auto& b) { return a.first > b.first; });
  // |p_i - p_j| <= r_i + r_j: once that bound cannot beat the best, no later pair can either.
  double best = 0.0;
  for (std::size_t a = 0; a < by_radius.size(); ++a) {
    const auto [ra, ia] = by_radius[a];
    if (2.0 * ra <= best) break;
    for (std::size_t b = a + 1; b < by_radius.size(); ++b) {
      const auto [rb, ib] = by_radius[b];
      if (ra + rb <= best) break;
      best = std::max(best, (p.col(ia) - p.col(ib)).norm());
    }
  }
  return best;
}

double meshArea(const TriangleMesh& mesh) {
  double area = 0.0;
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f)).cast<double>();
    const Eigen::Vector3d b = mesh.vertices.col(mesh.faces(1, f)).cast<double>();
    const Eigen::Vector3d c = mesh.vertices.col(mesh.faces(2, f)).cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

Eigen::Vector3f sampleTexture(const cv::Mat& texture, float u, float v) {
  const int w = texture.cols, h = texture.rows;
  const float x = (u - std::floor(u)) * float(w) - 0.5f;  // in [-0.5, w - 0.5)
  const float y = (1.f - (v - std::floor(v))) * float(h) - 0.5f;
  const float fx = std::floor(x), fy = std::floor(y);
  const float ax = x - fx, ay = y - fy;
  // Wrap without integer division: the floors lie in [-1, size - 1].
  int x0 = int(fx), y0 = int(fy);
  int x1 = x0 + 1, y1 = y0 + 1;
  if (x0 < 0) x0 = w - 1;
  if (x1 >= w) x1 = 0;
  if (y0 < 0) y0 = h - 1;
  if (y1 >= h) y1 = 0;
  const auto* r0 = texture.ptr<cv::Vec3b>(y0);
  const auto* r1 = texture.ptr<cv::Vec3b>(y1);
  const float w00 = (1.f - ax) * (1.f - ay), w01 = ax * (1.f - ay), w10 = (1.f - ax) * ay, w11 = ax * ay;
  Eigen::Vector3f rgb;
  for (int c = 0; c < 3; ++c)
    rgb[2 - c] = w00 * r0[x0][c] + w01 * r0[x1][c] + w10 * r1[x0][c] + w11 * r1[x1][c];
  return rgb * (1.f / 255.f);
}

std::vector<cv::Mat> texturePyramid(const cv::Mat& texture) {
  std::vector<cv::Mat> levels{texture};
  while (levels.back().cols > 1 && levels.back().rows > 1) {
    cv::Mat next;
    cv::resize(levels.back(), next,
               cv::Size(std::max(1, levels.back().cols / 2), std::max(1, levels.back().rows / 2)), 0, 0,
               cv::INTER_AREA);
    levels.push_back(next);
  }
  return levels;
}

std::vector<float> texelDensity(const TriangleMesh& mesh) {
  std::vector<float> density;
  if (!mesh.hasTexture()) return density;
  const float texels = float(mesh.material.texture.cols) * float(mesh.material.texture.rows);
  density.resize(std::size_t(mesh.triangleCount()));
  for (Eigen::Index f = 0; f < mesh.triangleCount(); ++f) {
    const auto i0 = mesh.faces(0, f), i1 = mesh.faces(1, f), i2 = mesh.faces(2, f);
    const Eigen::Vector2f du = mesh.uvs.col(i1) - mesh.uvs.col(i0), dv = mesh.uvs.col(i2) - mesh.uvs.col(i0);
    const float uv_area = 0.5f * std::abs(du.x() * dv.y() - du.y() * dv.x());
    const float area = 0.5f * (mesh.vertices.col(i1) - mesh.vertices.col(i0))
                                  .cross(mesh.vertices.col(i2) - mesh.vertices.col(i0))
                                  .norm();
    density[std::size_t(f)] = area > 0.f ? texels * uv_area / area : 0.f;
  }
  return density;
}

int mipLevel(float density, float footprint_area, int levels) {
  const float texels = density * footprint_area;
  // floor(log2(x) / 2) = floor(ilogb(x) / 2): the exponent bits, no logarithm.
  const int level = texels > 1.f ? std::ilogb(texels) / 2 : 0;
  return std::max(0, std::min(level, levels - 1));
}

void writePly(const std::string& path, const TriangleMesh& mesh, LengthUnit unit,
              const std::string& texture_file) {
  validateMesh(mesh, path);
  std::ofstream out(path, std::ios::binary);
  if (!out) fail(path, "cannot open for writing");
  const bool uv = mesh.uvs.cols() == mesh.vertices.cols();
  const bool color = mesh.hasVertexColors();
  out << "ply\nformat binary_little_endian 1.0\ncomment written by poseservo, unit "
      << (unit == LengthUnit::meter ? "m" : "mm") << "\n";
  if (!texture_file.empty() && mesh.hasTexture()) out << "comment TextureFile " << texture_file << "\n";
  out << "element vertex " << mesh.vertices.cols()
      << "\nproperty float x\nproperty float y\nproperty float z\n"
         "property float nx\nproperty float ny\nproperty float nz\n";
  if (color) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (uv) out << "property float texture_u\nproperty float texture_v\n";
  out << "element face " << mesh.faces.cols() << "\nproperty list uchar int vertex_indices\nend_header\n";
  const float scale = float(1.0 / metresPerUnit(unit));
  std::vector<char> buffer;
  auto put = [&buffer](const auto& value) {
    const char* bytes = reinterpret_cast<const char*>(&value);
    buffer.insert(buffer.end(), bytes, bytes + sizeof(value));
  };
  for (Eigen::Index v = 0; v < mesh.vertices.cols(); ++v) {
    for (int k = 0; k < 3; ++k) put(float(scale * mesh.vertices(k, v)));
    for (int k = 0; k < 3; ++k) put(mesh.normals(k, v));
    if (color)
      for (int k = 0; k < 3; ++k)
        put(std::uint8_t(std::lround(255.f * std::clamp(mesh.colors(k, v), 0.f, 1.f))));
    if (uv) {
      put(mesh.uvs(0, v));
      put(mesh.uvs(1, v));
    }
  }
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    put(std::uint8_t(3));
    for (int k = 0; k < 3; ++k) put(std::int32_t(mesh.faces(k, f)));
  }
  out.write(buffer.data(), std::streamsize(buffer.size()));
  if (!texture_file.empty() && mesh.hasTexture()) {
    const std::string texture_path = (fs::path(path).parent_path() / texture_file).string();
    if (!cv::imwrite(texture_path, mesh.material.texture)) fail(texture_path, "cannot write texture");
  }
  if (!out) fail(path, "write failed");
}

}  // namespace poseservo
