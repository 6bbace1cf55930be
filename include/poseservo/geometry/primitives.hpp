#pragma once
/// Procedural objects: analytic shapes as triangle meshes with UVs, seeded procedural textures,
/// and the built-in objects described in data/objects/*.yaml (textured box, labelled can, bottle...).
#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "poseservo/geometry/mesh.hpp"

namespace poseservo {

/// Box centred at O, edges along the axes. 24 vertices (flat normals); each face maps to its own
/// cell of a 3 x 2 texture atlas, so a texture tells the faces apart.
TriangleMesh makeBox(const Eigen::Vector3f& size);
/// UV sphere centred at O.
TriangleMesh makeSphere(float radius, int rings = 32, int segments = 64);
/// Surface of revolution about z of a profile of (radius, z) points listed bottom to top. A profile
/// point with radius 0 closes the surface there. Normals are smooth across profile corners below
/// `crease_deg` and split above it. u runs around z, v along the profile.
TriangleMesh makeLathe(const std::vector<Eigen::Vector2f>& profile, int segments = 64,
                       float crease_deg = 35.f);
/// Closed cylinder centred at O, axis z (a can).
TriangleMesh makeCylinder(float radius, float height, int segments = 64);
/// Bottle centred at O, axis z: body, rounded shoulder, neck and cap.
TriangleMesh makeBottle(float radius, float height, int segments = 64);
/// Square in the z = 0 plane facing +z, centred at O.
TriangleMesh makePlane(float size_x, float size_y);

/// A seeded procedural texture (readConfig keys = field names).
struct TextureConfig {
  std::string pattern = "blobs";  ///< blobs | checker | stripes | wood | flat
  int size = 512;                 ///< edge length, pixels
  int seed = 1;
  std::array<double, 3> base_color{0.8, 0.75, 0.6};  ///< RGB [0, 1]
  int cells = 8;                                     ///< checker cells / stripes / blobs per edge
  std::string text;                                  ///< printed across the texture when not empty
};
void readConfig(ConfigMap& map, TextureConfig& config);
/// The texture as a CV_8UC3 BGR image; the same config gives the same pixels on every machine.
cv::Mat makeTexture(const TextureConfig& config);

/// A built-in object: a shape, its dimensions (metres) and its texture.
struct ProceduralObjectConfig {
  std::string name;
  std::string shape =
      "box";  ///< box [x y z] | cylinder [radius height] | bottle [radius height] | sphere [radius]
  std::vector<double> size{};  ///< dimensions for the shape, metres
  int segments = 64;           ///< tessellation around the axis (cylinder, bottle, sphere)
  double specular = 0.15;
  TextureConfig texture{};
};
void readConfig(ConfigMap& map, ProceduralObjectConfig& config);
/// Builds the mesh; throws InvalidArgument when `size` does not fit `shape`.
TriangleMesh makeProceduralObject(const ProceduralObjectConfig& config);

/// Names of the objects in data/objects/ (file stems).
std::vector<std::string> builtinObjectNames();
/// An object by built-in name ("labelled_can"), by a procedural .yaml path, or by any mesh path.
TriangleMesh loadObject(const std::string& name_or_path, const MeshLoadOptions& options = {});

}  // namespace poseservo
