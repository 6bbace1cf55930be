#pragma once
/// Triangle meshes of objects: loading through assimp (OBJ+MTL, PLY, STL, DAE, GLB, ...), units,
/// normals, validation and the few measures the datasets need (bounds, diameter).
///
/// A mesh lives in its object frame O and is stored in metres. Storage is float: renderers and
/// trackers work in float and a 16k-triangle YCB model is 200 kB instead of 400 kB.
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace poseservo {

class ConfigMap;

/// Length unit of the numbers in a mesh file. Never guessed: BOP models are in mm, YCB OBJ in m.
enum class LengthUnit { meter, millimeter };
/// "m" / "meter" / "mm" / "millimeter"; throws InvalidArgument naming the accepted spellings.
LengthUnit parseLengthUnit(std::string_view name);
double metresPerUnit(LengthUnit unit);

/// How a surface looks. Colours are RGB in [0, 1]; the texture is an OpenCV BGR image.
struct Material {
  Eigen::Vector3f diffuse{0.7f, 0.7f, 0.7f};  ///< used where there is neither texture nor vertex colour
  float specular = 0.15f;                     ///< Blinn-Phong weight
  float shininess = 40.f;                     ///< Blinn-Phong exponent
  cv::Mat texture;                            ///< CV_8UC3 BGR, sampled at the vertex UVs; empty if none
};

/// An indexed triangle mesh in metres, in its object frame O.
struct TriangleMesh {
  using Faces = Eigen::Matrix<std::uint32_t, 3, Eigen::Dynamic>;
  std::string name;
  Eigen::Matrix3Xf vertices;  ///< p_OV, one column per vertex
  Eigen::Matrix3Xf normals;   ///< unit vertex normals (same count as vertices)
  Eigen::Matrix2Xf uvs;       ///< texture coordinates (u right, v up as in OBJ); empty if none
  Eigen::Matrix3Xf colors;    ///< vertex colours, RGB [0, 1]; empty if none
  Faces faces;                ///< vertex indices, counter-clockwise seen from outside
  Material material;

  Eigen::Index vertexCount() const { return vertices.cols(); }
  Eigen::Index triangleCount() const { return faces.cols(); }
  bool hasTexture() const { return !material.texture.empty() && uvs.cols() == vertices.cols(); }
  bool hasVertexColors() const { return colors.cols() == vertices.cols() && colors.cols() > 0; }
};

/// Options of loadMesh; readConfig keys = field names ("unit": "m" or "mm").
struct MeshLoadOptions {
  LengthUnit unit = LengthUnit::meter;
  bool recompute_normals = false;  ///< ignore the file's normals (they are computed when missing anyway)
  int max_texture_size = 0;        ///< downsample larger textures to this edge length (0: keep)
};
void readConfig(ConfigMap& map, MeshLoadOptions& options);

/// Loads every triangle of a mesh file into one mesh (node transforms applied; Collada keeps its
/// axes and converts its declared unit to metres, so load it with unit m). Throws InputError
/// naming the file when it is missing, unreadable, has no triangles or non-finite vertices. A
/// missing texture file is a warning: the mesh falls back to its flat diffuse colour. Sub-meshes
/// with different colours and no texture get vertex colours; only the first texture is kept.
TriangleMesh loadMesh(const std::string& path, const MeshLoadOptions& options = {});

/// Writes a binary little-endian PLY (x y z, nx ny nz, texture_u texture_v, red green blue as the
/// mesh has them), lengths in `unit`, as BOP's models/obj_XXXXXX.ply; the texture is written beside
/// it as `texture_file` (a comment `TextureFile` line references it) when the mesh has one.
void writePly(const std::string& path, const TriangleMesh& mesh, LengthUnit unit = LengthUnit::millimeter,
              const std::string& texture_file = {});

/// Area-weighted vertex normals from the faces (vertices on no face get +z).
void computeVertexNormals(TriangleMesh& mesh);

/// Throws InputError (file = `source`) if the mesh is empty, has non-finite values, indices out of
/// range or attribute arrays of the wrong size. Degenerate triangles are allowed.
void validateMesh(const TriangleMesh& mesh, const std::string& source);

/// Axis-aligned bounds in O.
struct Aabb {
  Eigen::Vector3f min{Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity())};
  Eigen::Vector3f max{Eigen::Vector3f::Constant(-std::numeric_limits<float>::infinity())};
  Eigen::Vector3f size() const { return max - min; }
  Eigen::Vector3f center() const { return 0.5f * (min + max); }
};
Aabb meshBounds(const TriangleMesh& mesh);

/// Largest distance between two vertices (BOP's "diameter"), metres. Exact: an all-pairs search
/// pruned by the triangle inequality about the centroid (milliseconds for 10k vertices).
double meshDiameter(const TriangleMesh& mesh);

/// Total surface area, m^2.
double meshArea(const TriangleMesh& mesh);

/// Bilinear texture lookup (u, v in [0, 1], v up; wraps), RGB in [0, 1]. The texture must be CV_8UC3.
Eigen::Vector3f sampleTexture(const cv::Mat& texture_bgr, float u, float v);

/// The texture and its halvings (area averages) down to one pixel: level k averages 4^k texels.
std::vector<cv::Mat> texturePyramid(const cv::Mat& texture_bgr);

/// Per face: level-0 texels per square metre of surface (uv area x texture size / face area; 0
/// for a degenerate face). Empty for a mesh without texture.
std::vector<float> texelDensity(const TriangleMesh& mesh);

/// The pyramid level whose texels match a footprint of `footprint_area` m^2 on a surface of
/// `density` texels per m^2 (the finest level with fewer than 4 of its texels in the footprint).
int mipLevel(float density, float footprint_area, int levels);

}  // namespace poseservo
