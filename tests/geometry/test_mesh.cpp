// Meshes: procedural shapes against closed forms, PLY round trip, assimp loading of OBJ/STL with
// missing textures and broken files, built-in objects, and the YCB models when present.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <opencv2/core.hpp>

#include <nlohmann/json.hpp>

#include "poseservo/core/error.hpp"
#include "poseservo/core/log.hpp"
#include "poseservo/geometry/mesh.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo {
namespace {

// Signed volume by the divergence theorem: positive iff the faces are oriented outwards.
double signedVolume(const TriangleMesh& mesh) {
  double volume = 0.0;
  for (Eigen::Index f = 0; f < mesh.triangleCount(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f)).cast<double>();
    const Eigen::Vector3d b = mesh.vertices.col(mesh.faces(1, f)).cast<double>();
    const Eigen::Vector3d c = mesh.vertices.col(mesh.faces(2, f)).cast<double>();
    volume += a.dot(b.cross(c)) / 6.0;
  }
  return volume;
}

void writeText(const std::filesystem::path& path, const std::string& text) { std::ofstream(path) << text; }

TEST(Primitives, BoxMatchesClosedForms) {
  const Eigen::Vector3f size(0.1f, 0.2f, 0.3f);
  const TriangleMesh box = makeBox(size);
  EXPECT_EQ(box.triangleCount(), 12);
  EXPECT_NEAR(signedVolume(box), 0.1 * 0.2 * 0.3, 1e-9);
  EXPECT_NEAR(meshArea(box), 2 * (0.1 * 0.2 + 0.2 * 0.3 + 0.1 * 0.3), 1e-7);  // float vertices
  EXPECT_NEAR(meshDiameter(box), std::sqrt(0.01 + 0.04 + 0.09), 1e-7);
  const Aabb bounds = meshBounds(box);
  EXPECT_TRUE(bounds.size().isApprox(size, 1e-6f));
  EXPECT_TRUE(bounds.center().isZero(1e-7f));
  // Flat outward normals: each face's normal points along its vertices' dominant axis.
  for (Eigen::Index v = 0; v < box.vertexCount(); ++v)
    EXPECT_NEAR(box.normals.col(v).dot(box.vertices.col(v).cwiseQuotient(0.5f * size)), 1.0, 1e-5);
  // UVs cover the 3 x 2 atlas cells without leaving [0, 1].
  EXPECT_GE(box.uvs.minCoeff(), 0.f);
  EXPECT_LE(box.uvs.maxCoeff(), 1.f);
}

TEST(Primitives, CylinderVolumeIsThePrismOfItsPolygon) {
  const int n = 48;
  const float r = 0.04f, h = 0.1f;
  const TriangleMesh can = makeCylinder(r, h, n);
  // Inscribed n-gon area = n/2 r^2 sin(2 pi / n).
  const double polygon = 0.5 * n * double(r) * double(r) * std::sin(2 * std::numbers::pi / n);
  EXPECT_NEAR(signedVolume(can), polygon * double(h), 1e-9);
  // Side normals are radial, cap normals axial.
  for (Eigen::Index v = 0; v < can.vertexCount(); ++v) {
    const Eigen::Vector3f p = can.vertices.col(v), nrm = can.normals.col(v);
    EXPECT_NEAR(nrm.norm(), 1.f, 1e-5f);
    if (std::abs(nrm.z()) < 1e-6f) {
      EXPECT_NEAR(nrm.head<2>().dot(p.head<2>() / r), 1.f, 1e-4f);
    }
  }
  validateMesh(can, "cylinder");
}

TEST(Primitives, SphereAndBottleAreClosedAndOutward) {
  const TriangleMesh sphere = makeSphere(0.05f, 24, 48);
  EXPECT_GT(signedVolume(sphere), 0.95 * 4.0 / 3.0 * std::numbers::pi * 1.25e-4);
  EXPECT_LT(signedVolume(sphere), 4.0 / 3.0 * std::numbers::pi * 1.25e-4);
  for (Eigen::Index v = 0; v < sphere.vertexCount(); ++v)
    EXPECT_NEAR(sphere.normals.col(v).dot(sphere.vertices.col(v) / 0.05f), 1.f, 1e-4f);
  const TriangleMesh bottle = makeBottle(0.035f, 0.19f);
  EXPECT_GT(signedVolume(bottle), 0.0);
  EXPECT_LT(signedVolume(bottle), std::numbers::pi * 0.035 * 0.035 * 0.19);
  EXPECT_NEAR(meshBounds(bottle).size().z(), 0.19f, 1e-6f);
}

TEST(Primitives, ProceduralTexturesAreDeterministic) {
  TextureConfig config;
  config.text = "ABC";
  const cv::Mat a = makeTexture(config), b = makeTexture(config);
  ASSERT_EQ(a.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  config.seed = 2;
  EXPECT_GT(cv::norm(a, makeTexture(config), cv::NORM_L1), 0.0);
  config.pattern = "zigzag";
  EXPECT_THROW(makeTexture(config), InvalidArgument);
}

TEST(Primitives, EveryBuiltinObjectLoads) {
  const auto names = builtinObjectNames();
  ASSERT_GE(names.size(), 3u);
  for (const auto& name : names) {
    const TriangleMesh mesh = loadObject(name);
    EXPECT_EQ(mesh.name, name);
    EXPECT_GT(signedVolume(mesh), 0.0) << name;
    validateMesh(mesh, name);
  }
  EXPECT_TRUE(loadObject("textured_box").hasTexture());
}

TEST(Primitives, BadObjectSpecNamesTheFile) {
  const auto dir = test::scratchDir();
  writeText(dir / "bad.yaml", "shape: box\nsize: [0.1, 0.2]\n");
  const std::string message = test::inputErrorOf([&] { loadObject((dir / "bad.yaml").string()); });
  EXPECT_NE(message.find("bad.yaml"), std::string::npos) << message;
  EXPECT_NE(message.find("[x, y, z]"), std::string::npos) << message;
  writeText(dir / "typo.yaml", "shape: box\nsize: [0.1, 0.2, 0.3]\nsegmnets: 4\n");
  const std::string typo = test::inputErrorOf([&] { loadObject((dir / "typo.yaml").string()); });
  EXPECT_NE(typo.find(":3"), std::string::npos) << typo;
}

TEST(MeshIo, PlyRoundTripInMillimetres) {
  const auto dir = test::scratchDir();
  TriangleMesh can = loadObject("labelled_can");
  writePly((dir / "obj_000001.ply").string(), can, LengthUnit::millimeter, "obj_000001.png");
  MeshLoadOptions options;
  options.unit = LengthUnit::millimeter;
  const TriangleMesh back = loadMesh((dir / "obj_000001.ply").string(), options);
  // assimp merges identical vertices, so compare faces (kept in order) rather than vertex lists.
  ASSERT_EQ(back.triangleCount(), can.triangleCount());
  EXPECT_NEAR(meshArea(back), meshArea(can), 1e-6 * meshArea(can));  // mm floats
  EXPECT_TRUE(meshBounds(back).min.isApprox(meshBounds(can).min, 1e-6f));
  EXPECT_TRUE(back.hasTexture());
  EXPECT_EQ(cv::norm(back.material.texture, can.material.texture, cv::NORM_INF), 0.0);
  for (Eigen::Index f = 0; f < can.triangleCount(); f += 17)
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT((back.vertices.col(back.faces(k, f)) - can.vertices.col(can.faces(k, f))).norm(), 1e-6f);
      EXPECT_LT((back.uvs.col(back.faces(k, f)) - can.uvs.col(can.faces(k, f))).norm(), 1e-6f);
    }
}

/// loadMesh, collecting the warnings it logs (one a line) into `warnings`.
TriangleMesh loadMeshWarning(const std::string& path, std::string& warnings) {
  const auto previous = log::setSink([&](log::Level level, std::string_view message) {
    if (level == log::Level::warn) warnings += std::string(message) + "\n";
  });
  try {
    TriangleMesh mesh = loadMesh(path);
    log::setSink(previous);
    return mesh;
  } catch (...) {
    log::setSink(previous);
    throw;
  }
}

TEST(MeshIo, ObjWithMissingMaterialLibraryWarns) {
  const auto dir = test::scratchDir();
  writeText(dir / "grey.obj", "mtllib  gone.mtl \nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  std::string warnings;
  const TriangleMesh mesh = loadMeshWarning((dir / "grey.obj").string(), warnings);
  EXPECT_NE(warnings.find("material library 'gone.mtl' (mtllib) is missing"), std::string::npos) << warnings;
  EXPECT_NE(warnings.find("grey.obj"), std::string::npos) << warnings;
  EXPECT_EQ(mesh.triangleCount(), 1);
}

TEST(MeshIo, ObjWithMissingTextureWarnsAndFallsBack) {
  const auto dir = test::scratchDir();
  writeText(dir / "tri.mtl", "newmtl red\nKd 0.9 0.1 0.1\nmap_Kd missing.png\n");
  writeText(dir / "tri.obj",
            "mtllib tri.mtl\nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\n"
            "f 1/1 3/3 2/2\nf 1/1 2/2 4/3\nf 1/1 4/3 3/2\nf 2/2 3/3 4/1\n");
  std::string warnings;
  const TriangleMesh mesh = loadMeshWarning((dir / "tri.obj").string(), warnings);
  EXPECT_NE(warnings.find("missing.png"), std::string::npos) << warnings;
  EXPECT_FALSE(mesh.hasTexture());
  EXPECT_TRUE(mesh.material.diffuse.isApprox(Eigen::Vector3f(0.9f, 0.1f, 0.1f)));
  EXPECT_EQ(mesh.triangleCount(), 4);
  EXPECT_NEAR(signedVolume(mesh), 1.0 / 6.0, 1e-7);  // faces were given outwards
  // Normals were missing and are computed: unit, pointing away from the centroid.
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
    EXPECT_NEAR(mesh.normals.col(v).norm(), 1.f, 1e-5f);
    EXPECT_GT(mesh.normals.col(v).dot(mesh.vertices.col(v) - Eigen::Vector3f::Constant(0.25f)), 0.f);
  }
}

TEST(MeshIo, StlInMillimetres) {
  const auto dir = test::scratchDir();
  writeText(dir / "tri.stl",
            "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 100 0 0\nvertex 0 50 0\nendloop\n"
            "endfacet\nendsolid t\n");
  MeshLoadOptions options;
  options.unit = LengthUnit::millimeter;
  const TriangleMesh mesh = loadMesh((dir / "tri.stl").string(), options);
  EXPECT_NEAR(meshArea(mesh), 0.5 * 0.1 * 0.05, 1e-9);
  EXPECT_NEAR(mesh.normals.col(0).z(), 1.f, 1e-6f);
}

TEST(MeshIo, ColladaKeepsItsAxesAndAppliesItsUnit) {
  // Declared in millimetres with z up: vertices come out in metres, axes untouched.
  const auto dir = test::scratchDir();
  writeText(dir / "tri.dae", R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries><geometry id="tri" name="tri"><mesh>
    <source id="pos"><float_array id="pos-array" count="9">0 0 0 100 0 0 0 200 0</float_array>
      <technique_common><accessor source="#pos-array" count="3" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="vtx"><input semantic="POSITION" source="#pos"/></vertices>
    <triangles count="1"><input semantic="VERTEX" source="#vtx" offset="0"/><p>0 1 2</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="Scene" name="Scene">
    <node id="n" name="n"><instance_geometry url="#tri"/></node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#Scene"/></scene>
</COLLADA>)");
  const TriangleMesh mesh = loadMesh((dir / "tri.dae").string());
  const Aabb box = meshBounds(mesh);
  EXPECT_TRUE(box.max.isApprox(Eigen::Vector3f(0.1f, 0.2f, 0.f), 1e-6f)) << box.max.transpose();
  EXPECT_NEAR(box.min.norm(), 0.f, 1e-7f);
  EXPECT_NEAR(mesh.normals.col(0).z(), 1.f, 1e-6f);
}

// A binary glTF (GLB) of one triangle written byte by byte: header, JSON chunk, BIN chunk.
void writeGlbTriangle(const std::filesystem::path& path) {
  const std::string json =
      R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],"buffers":[{"byteLength":44}],)"
      R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":6}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,2,0]},)"
      R"({"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}]})";
  std::string json_chunk = json;
  while (json_chunk.size() % 4) json_chunk += ' ';
  std::string bin(44, '\0');
  const float positions[9] = {0, 0, 0, 1, 0, 0, 0, 2, 0};
  const std::uint16_t indices[3] = {0, 1, 2};
  std::memcpy(bin.data(), positions, sizeof positions);
  std::memcpy(bin.data() + 36, indices, sizeof indices);
  std::string out;
  auto u32 = [&out](std::uint32_t v) { out.append(reinterpret_cast<const char*>(&v), 4); };
  out += "glTF";
  u32(2);
  u32(std::uint32_t(12 + 8 + json_chunk.size() + 8 + bin.size()));
  u32(std::uint32_t(json_chunk.size()));
  out += "JSON";
  out += json_chunk;
  u32(std::uint32_t(bin.size()));
  out += std::string("BIN\0", 4);
  out += bin;
  std::ofstream(path, std::ios::binary) << out;
}

TEST(MeshIo, GlbTriangle) {
  const auto dir = test::scratchDir();
  writeGlbTriangle(dir / "tri.glb");
  const TriangleMesh mesh = loadMesh((dir / "tri.glb").string());
  EXPECT_EQ(mesh.triangleCount(), 1);
  EXPECT_NEAR(meshArea(mesh), 1.0, 1e-7);
  EXPECT_TRUE(meshBounds(mesh).max.isApprox(Eigen::Vector3f(1.f, 2.f, 0.f)));
  EXPECT_NEAR(std::abs(mesh.normals.col(0).z()), 1.f, 1e-6f);
}

TEST(MeshIo, BrokenFilesNameTheFile) {
  const auto dir = test::scratchDir();
  EXPECT_NE(test::inputErrorOf([&] { loadMesh((dir / "nope.obj").string()); }).find("not found"),
            std::string::npos);
  writeText(dir / "points.obj", "v 0 0 0\nv 1 0 0\n");
  const std::string empty = test::inputErrorOf([&] { loadMesh((dir / "points.obj").string()); });
  EXPECT_NE(empty.find("points.obj"), std::string::npos) << empty;
  writeText(dir / "garbage.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n");
  const std::string garbage = test::inputErrorOf([&] { loadMesh((dir / "garbage.ply").string()); });
  EXPECT_NE(garbage.find("garbage.ply"), std::string::npos) << garbage;
  TriangleMesh bad = makeBox(Eigen::Vector3f::Constant(0.1f));
  bad.vertices(1, 5) = std::numeric_limits<float>::quiet_NaN();
  const std::string nan = test::inputErrorOf([&] { validateMesh(bad, "in-memory box"); });
  EXPECT_NE(nan.find("vertex 5"), std::string::npos) << nan;
  bad = makeBox(Eigen::Vector3f::Constant(0.1f));
  bad.faces(2, 3) = 99;
  EXPECT_NE(test::inputErrorOf([&] { validateMesh(bad, "box"); }).find("face 3"), std::string::npos);
}

TEST(MeshIo, YcbModelsMatchTheirModelsInfo) {
  const auto ycb = test::sharedData("ycb/models_info.json");
  if (!ycb) GTEST_SKIP() << "../shared/data/ycb is absent: the YCB model check is skipped";
  std::ifstream in(*ycb);
  const auto info = nlohmann::json::parse(in);
  int checked = 0;
  for (const auto& [id, entry] : info.items()) {
    if (checked == 3) break;  // three models keep the test quick; the benchmarks load the rest
    MeshLoadOptions options;
    options.max_texture_size = 512;
    const TriangleMesh mesh =
        loadMesh((ycb->parent_path() / entry["mesh"].get<std::string>()).string(), options);
    EXPECT_TRUE(mesh.hasTexture()) << id;
    EXPECT_GT(mesh.triangleCount(), 10000) << id;
    EXPECT_NEAR(1000.0 * meshDiameter(mesh), entry["diameter"].get<double>(), 0.05) << id;
    const Aabb box = meshBounds(mesh);
    EXPECT_NEAR(1000.0 * double(box.min.x()), entry["min_x"].get<double>(), 0.05) << id;
    EXPECT_NEAR(1000.0 * double(box.size().z()), entry["size_z"].get<double>(), 0.05) << id;
    ++checked;
  }
}

}  // namespace
}  // namespace poseservo

namespace poseservo {
namespace {

// The texture pyramid averages 2 x 2 texels per level, and the level picked for a footprint holds
// 1-4 of its texels in it: a one-texel checker turns grey from the level where a texel covers two.
TEST(Textures, ThePyramidAveragesAndTheLevelMatchesTheFootprint) {
  TriangleMesh plane = makePlane(0.1f, 0.1f);  // uv [0, 1]^2 on 0.1 m x 0.1 m
  EXPECT_TRUE(texelDensity(plane).empty());    // no texture yet
  plane.material.texture = cv::Mat(64, 64, CV_8UC3);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      plane.material.texture.at<cv::Vec3b>(y, x) = cv::Vec3b::all((x + y) % 2 ? 255 : 0);
  const std::vector<cv::Mat> pyramid = texturePyramid(plane.material.texture);
  ASSERT_EQ(pyramid.size(), 7u);  // 64, 32, ..., 1
  EXPECT_EQ(pyramid[1].cols, 32);
  EXPECT_EQ(pyramid[6].cols, 1);
  for (std::size_t level = 1; level < pyramid.size(); ++level)
    EXPECT_NEAR(pyramid[level].at<cv::Vec3b>(0, 0)[0], 127.5, 0.5) << "level " << level;
  const std::vector<float> density = texelDensity(plane);
  ASSERT_EQ(density.size(), 2u);
  for (const float d : density) EXPECT_NEAR(d, 4096.f / 0.01f, 1.f);  // texels per m^2
  const float texel = 0.1f / 64.f;                                    // m
  const auto level = [&](float footprint_texels) {
    return mipLevel(density[0], (footprint_texels * texel) * (footprint_texels * texel), 7);
  };
  EXPECT_EQ(level(0.f), 0);
  EXPECT_EQ(level(0.5f), 0);
  EXPECT_EQ(level(1.9f), 0);
  EXPECT_EQ(level(2.1f), 1);  // 4.4 texels of level 0, 1.1 of level 1
  EXPECT_EQ(level(3.9f), 1);
  EXPECT_EQ(level(4.1f), 2);
  EXPECT_EQ(level(1000.f), 6);  // the coarsest level
}

/// A PLY file's text and a part of the message loadMesh must refuse it with.
struct RefusedPly {
  std::string text, expected;
};

/// Writes each case to `dir`/<prefix>_<row>.ply and expects loadMesh to refuse it, naming the file.
void expectEachRefused(const std::filesystem::path& dir, const std::string& prefix,
                       const std::vector<RefusedPly>& cases) {
  int row = 0;
  for (const RefusedPly& c : cases) {
    const std::string path = (dir / (prefix + "_" + std::to_string(row++) + ".ply")).string();
    std::ofstream(path, std::ios::binary) << c.text;
    const std::string message = test::inputErrorOf([&] { loadMesh(path); });
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << "row " << row << ": " << message;
  }
}

// A PLY header that claims more than the file holds is refused before anything is allocated for
// it (a 3-vertex file claiming 10^9 vertices once took 12 GB before failing).
TEST(MeshIo, PlyHeadersThatClaimMoreThanTheFileHoldsAreRefused) {
  const auto dir = test::scratchDir();
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  auto ascii = [&](const std::string& vertices, const std::string& faces) {
    return "ply\nformat ascii 1.0\nelement vertex " + vertices +
           "\nproperty float x\nproperty float y\nproperty float z\nelement face " + faces +
           "\nproperty list uchar int vertex_indices\nend_header\n" + body;
  };
  const std::vector<RefusedPly> cases{
      {ascii("1000000000", "1"), "declares 1000000000 'vertex' entries"},
      {ascii("10000000", "1"), "declares 10000000 'vertex' entries"},
      {ascii("3", "5000000"), "declares 5000000 'face' entries"},
      {ascii("99999999999999", "1"), "at most 2^31"},
      {ascii("-3", "1"), "no valid count: '-3'"},
      {ascii("three", "1"), "no valid count: 'three'"},
      {"ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n" +
           std::string(36, '\0'),
       "at least 12000 bytes"},
      {"ply\nformat ascii 1.0\nelement vertex 3\n" + std::string(70000, '#'), "longer than 64 KiB"},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n", "no end_header"},
      // assimp read the digits of this name as a count and allocated 64 GB (fuzz_ply's finding).
      {"ply\nformat binary_little_endian 1.0\nelement 6666666666666666666666vertex 3\nproperty float x\n"
       "property float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\n"
       "end_header\n" +
           std::string(36, '\0'),
       "element name '6666666666666666666666vertex' does not start with a letter"},
  };
  expectEachRefused(dir, "bad", cases);
  // The honest file loads.
  const std::string good = (dir / "good.ply").string();
  std::ofstream(good) << ascii("3", "1");
  EXPECT_EQ(loadMesh(good).faces.cols(), 1);
}

// A list's count in the body is checked before assimp reserves it: a face of 2^31 - 1 indices in
// a 90-byte file asked for 16 GB (fuzz_ply's finding, 2026-12-25).
TEST(MeshIo, PlyListCountsBeyondTheFileAreRefused) {
  const auto dir = test::scratchDir();
  const std::string ascii_header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
  // Three vertices at the origin and one face; its indices 0, 1, 2 as int32 in the file's byte order.
  auto binary = [](const std::string& format, const std::string& count_type, const std::string& count) {
    const bool big = format == "binary_big_endian";
    std::string indices(12, '\0');
    for (int k = 0; k < 3; ++k) indices[std::size_t(4 * k + (big ? 3 : 0))] = char(k);
    std::string text = "ply\nformat " + format +
                       " 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                       "element face 1\nproperty list " +
                       count_type + " int vertex_indices\nend_header\n";
    return text + std::string(36, '\0') + count + indices;
  };
  const std::vector<RefusedPly> cases{
      {ascii_header + "2147483647 0 1 2\n", "entry 0: list 'vertex_indices' claims 2147483647 items"},
      {ascii_header + "-1 0 1 2\n", "count '-1' is not a whole number from 0 (uchar)"},
      {ascii_header + "4 0 1 2\n", "claims 4 items; the line holds 3"},
      {ascii_header + "3x 0 1 2\n", "count '3x' is not a whole number"},
      {ascii_header + "  \n", "list_4.ply:13: PLY element 'face' (header line 7) entry 0: empty line"},
      {ascii_header.substr(0, ascii_header.size() - 1) + "      \n",
       "list_5.ply:13: PLY element 'face' (header line 7) entry 0: the file ends"},
      // assimp reads one entry a line and a value up to what it cannot read: a line with more
      // values, or a value read in part, would shift a coordinate into a list's count.
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n0 0 0 7\n",
       "list_6.ply:8: PLY element 'vertex' (header line 3) entry 0: the line holds 4 values; the header's "
       "properties take 3"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty uchar z\n"
       "end_header\n0 0 0.5\n",
       "value '0.5' of uchar property 'z' is not a number"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n0 1. 0\n",
       "value '1.' of float property 'y'"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n0 0\r0\n",
       "control character 13 in the line"},
      {"ply\r\nformat binary_little_endian 1.0\r\nelement vertex 1\r\nproperty float x\r\nproperty float "
       "y\r\n"
       "property float z\r\nend_header\r\n" +
           std::string(12, '\0'),
       "end_header line ends in \\r\\n"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z nz\n"
       "end_header\n0 0 0\n",
       "PLY property line with words after its name: 'property float z nz'"},
      {"ply\nformat ascii 1.0\nelement vertex 1 2\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n0 0 0\n",
       "PLY element line with words after its count: '2'"},
      {"ply\nformat ascii 1.0\nformat ascii 1.0\nend_header\n", ":3: PLY header with a second format line"},
      {"ply\nformat ascii 1 4\nend_header\n", "PLY format line with words after its version: '4'"},
      {"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float "
       "z\nend_header",
       ":7: PLY end_header ends the file without a line end"},
      {"ply\nformat ascii 1.0\nelement vertez 1\nproperty float x\nproperty float y\nproperty float "
       "z\nend_header\n"
       "0 0 0\n",
       "PLY header declares no vertex element"},
      {"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nelement vertex "
       "1\nproperty "
       "float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n",
       ":3: PLY element 'face' comes before the vertex element"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float "
       "z\nelement vertex "
       "3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n0 0 0\n0 0 0\n0 0 0\n",
       ":7: PLY element 'vertex' declared twice (first on line 3)"},
      // The entries' sizes depend on the format: it comes first.
      {"ply\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nformat "
       "binary_little_endian "
       "1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" +
           std::string(12, '\0') + "\x09" + std::string(12, '\0'),
       ":6: PLY format line after an element line"},
      {binary("binary_little_endian", "int", std::string("\xff\xff\xff\xff", 4)), "claims -1 items"},
      {binary("binary_little_endian", "uint", std::string("\xff\xff\xff\x7f", 4)), "claims 2147483647 items"},
      {binary("binary_big_endian", "uint", std::string("\x00\x00\x00\x04", 4)), "claims 4 items"},
      {binary("binary_little_endian", "ushort", std::string("\x04\x00", 2)), "at most 3"},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list float int vertex_indices\nend_header\n",
       "is counted by a float"},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element extra 2147483647\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
       "declares 2147483647 'extra' entries"},
  };
  expectEachRefused(dir, "list", cases);
  // The same files with honest counts load, in either byte order.
  int good = 0;
  for (const std::string& text :
       {ascii_header + "3 0 1 2\n", binary("binary_little_endian", "uint", std::string("\x03\0\0\0", 4)),
        binary("binary_big_endian", "uchar", std::string("\x03", 1))}) {
    const std::string path = (dir / ("list_good_" + std::to_string(good++) + ".ply")).string();
    std::ofstream(path, std::ios::binary) << text;
    EXPECT_EQ(loadMesh(path).faces.cols(), 1) << text.substr(0, 60);
  }
}

}  // namespace
}  // namespace poseservo
