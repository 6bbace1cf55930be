#include "poseservo/sim/mujoco_camera.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cmath>
#include <sstream>
#include <string>

#include <mujoco/mujoco.h>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mujoco_files.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

namespace {

// An OpenGL context without a window: EGL on Mesa's surfaceless platform when it has one, else
// the default display.
struct EglContext {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;

  EglContext() {
    const auto platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (platform_display)
      display = platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (display == EGL_NO_DISPLAY) display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    EGLint major = 0, minor = 0;
    if (display == EGL_NO_DISPLAY || !eglInitialize(display, &major, &minor)) fail("no EGL display");
    const EGLint attributes[] = {EGL_RED_SIZE,
                                 8,
                                 EGL_GREEN_SIZE,
                                 8,
                                 EGL_BLUE_SIZE,
                                 8,
                                 EGL_ALPHA_SIZE,
                                 8,
                                 EGL_DEPTH_SIZE,
                                 24,
                                 EGL_STENCIL_SIZE,
                                 8,
                                 EGL_SURFACE_TYPE,
                                 EGL_PBUFFER_BIT,
                                 EGL_RENDERABLE_TYPE,
                                 EGL_OPENGL_BIT,
                                 EGL_NONE};
    EGLConfig config;
    EGLint count = 0;
    if (!eglChooseConfig(display, attributes, &config, 1, &count) || count < 1)
      fail("no EGL config with OpenGL");
    if (!eglBindAPI(EGL_OPENGL_API)) fail("EGL cannot bind OpenGL");
    context = eglCreateContext(display, config, EGL_NO_CONTEXT, nullptr);
    if (context == EGL_NO_CONTEXT) fail("no EGL context");
    makeCurrent();
  }
  // The display stays initialised: EGL has one per process, shared by every renderer (terminating
  // it would end the others' contexts too).
  ~EglContext() {
    if (display == EGL_NO_DISPLAY) return;
    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (context != EGL_NO_CONTEXT) eglDestroyContext(display, context);
  }
  // A context is current on one thread at a time: each use makes it current and releases it, so
  // that the renderer may be built on one thread and used on another.
  void release() { eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT); }
  void makeCurrent() {
    if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context))
      fail("cannot make the EGL context current");
  }
  [[noreturn]] void fail(const std::string& what) {
    std::ostringstream message;
    message << "MujocoRenderer: " << what << " (EGL error 0x" << std::hex << eglGetError()
            << "); headless rendering needs Mesa's EGL (libegl-mesa0, libgl1-mesa-dri)";
    display = EGL_NO_DISPLAY;
    throw Error(message.str());
  }
};

// MuJoCo's binary mesh format: counts, then vertices, normals, texture coordinates, faces.
std::string mshFile(const TriangleMesh& mesh, bool textured) {
  const int nv = int(mesh.vertexCount()), nt = textured ? nv : 0, nf = int(mesh.triangleCount());
  std::string bytes;
  auto append = [&bytes](const void* data, std::size_t size) {
    bytes.append(static_cast<const char*>(data), size);
  };
  const int header[4] = {nv, nv, nt, nf};
  append(header, sizeof header);
  append(mesh.vertices.data(), sizeof(float) * 3 * std::size_t(nv));
  append(mesh.normals.data(), sizeof(float) * 3 * std::size_t(nv));
  if (textured) {
    // MuJoCo's texture rows run top to bottom; OBJ's v runs up.
    Eigen::Matrix2Xf uv = mesh.uvs;
    uv.row(1) = (1.0f - uv.row(1).array()).matrix();
    append(uv.data(), sizeof(float) * 2 * std::size_t(nv));
  }
  const Eigen::Matrix<int, 3, Eigen::Dynamic> faces = mesh.faces.cast<int>();
  append(faces.data(), sizeof(int) * 3 * std::size_t(nf));
  return bytes;
}

Eigen::Vector4d mujocoQuaternion(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return {q.w(), q.x(), q.y(), q.z()};
}

}  // namespace

struct MujocoRenderer::Impl {
  PinholeCamerad camera;
  MujocoRendererConfig config;
  EglContext egl;
  mjModel* m = nullptr;
  mjData* d = nullptr;
  mjvScene scene;
  mjvOption option;
  mjvCamera view;
  mjrContext context;
  std::size_t meshes = 0;
  std::vector<unsigned char> rgb;
  std::vector<float> z;

  Impl(const PinholeCamerad& cam, const std::vector<const TriangleMesh*>& list, const MujocoRendererConfig& c,
       const BackgroundPlane* plane)
      : camera(cam), config(c) {
    mjv_defaultScene(&scene), mjv_defaultOption(&option), mjv_defaultCamera(&view),
        mjr_defaultContext(&context);
    compile(list, plane);
    d = mj_makeData(m);
    mjv_makeScene(m, &scene, 100 + int(list.size()));
    mjr_makeContext(m, &context, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &context);
    view.type = mjCAMERA_FIXED, view.fixedcamid = 0;
    egl.release();
  }
  ~Impl() {
    egl.makeCurrent();
    mjr_freeContext(&context);
    mjv_freeScene(&scene);
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
    egl.release();
  }
  void compile(const std::vector<const TriangleMesh*>& list, const BackgroundPlane* plane);
};

namespace {

void addFile(detail::MujocoFiles& files, const std::string& name, const std::string& bytes) {
  if (!files.add(name, bytes)) throw Error("MujocoRenderer: MuJoCo's virtual file system is full at " + name);
}

// A material (and its texture) in the MJCF assets; returns its name.
std::string materialOf(detail::MujocoFiles& files, const std::string& name, const Material& material,
                       bool textured, std::ostream& assets, const std::string& texture_options = "") {
  if (textured) {
    std::vector<unsigned char> png;
    cv::imencode(".png", material.texture, png);  // BGR in, PNG RGB out
    addFile(files, name + ".png", std::string(png.begin(), png.end()));
    assets << "<texture name=\"" << name << "\" type=\"2d\" file=\"" << name << ".png\"/>\n"
           << "<material name=\"" << name << "\" texture=\"" << name << "\" specular=\"0\"" << texture_options
           << "/>\n";
  } else {
    const Eigen::Vector3f& c = material.diffuse;
    assets << "<material name=\"" << name << "\" rgba=\"" << c.x() << ' ' << c.y() << ' ' << c.z()
           << " 1\" specular=\"0\"/>\n";
  }
  return name;
}

// The background plane: MuJoCo's plane geom through normal * offset, its texture repeated every
// tile_size along the ray caster's texture axes (the texture's phase is not matched).
std::string planeGeom(detail::MujocoFiles& files, const BackgroundPlane& plane, std::ostream& assets) {
  // 10 m square (MuJoCo's infinite plane maps its texture by the model's extent instead); 2 /
  // tile_size gives the ray caster's period (matched on rendered images: MuJoCo's plane texture
  // spans two units per repetition).
  const double repeat = 2.0 / plane.tile_size;
  std::ostringstream options;
  options << " texuniform=\"true\" texrepeat=\"" << repeat << ' ' << repeat << '"';
  const std::string material =
      materialOf(files, "plane", plane.material, !plane.material.texture.empty(), assets, options.str());
  // The plane's axes as the ray caster's texture axes: e1 = (x or y) x n, e2 = n x e1.
  const Eigen::Vector3d n = plane.normal_W.normalized();
  const Eigen::Vector3d e1 =
      (std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()).cross(n).normalized();
  Eigen::Matrix3d axes;
  axes << e1, n.cross(e1), n;
  const Eigen::Quaterniond q(axes);
  const Eigen::Vector3d p = plane.offset * n;
  std::ostringstream geom;
  geom.precision(17);
  geom << "<geom type=\"plane\" size=\"5 5 1\" pos=\"" << p.x() << ' ' << p.y() << ' ' << p.z()
       << "\" quat=\"" << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << "\" material=\""
       << material << "\" contype=\"0\" conaffinity=\"0\"/>\n";
  return geom.str();
}

}  // namespace

void MujocoRenderer::Impl::compile(const std::vector<const TriangleMesh*>& list,
                                   const BackgroundPlane* plane) {
  const CameraIntrinsics& in = camera.intrinsics();
  detail::MujocoFiles files;
  std::ostringstream xml, assets, bodies;
  xml.precision(17), assets.precision(17), bodies.precision(17);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const TriangleMesh& mesh = *list[i];
    const std::string id = std::to_string(i);
    addFile(files, "mesh" + id + ".msh", mshFile(mesh, mesh.hasTexture()));
    assets << "<mesh name=\"mesh" << id << "\" file=\"mesh" << id << ".msh\"/>\n";
    const std::string material = materialOf(files, "material" + id, mesh.material, mesh.hasTexture(), assets);
    bodies << "<body name=\"object" << id << "\" mocap=\"true\"><geom type=\"mesh\" mesh=\"mesh" << id
           << "\" material=\"" << material << "\" contype=\"0\" conaffinity=\"0\"/></body>\n";
  }
  if (plane) bodies << planeGeom(files, *plane, assets);
  const double fovy = 2.0 * std::atan(in.height / (2.0 * in.fy)) * 180.0 / M_PI;
  xml << "<mujoco>\n<compiler angle=\"degree\"/>\n<statistic extent=\"1\" center=\"0 0 0\"/>\n"
      << "<visual><global offwidth=\"" << in.width << "\" offheight=\"" << in.height << "\"/>"
      << "<map znear=\"" << config.near << "\" zfar=\"" << config.far << "\"/>"
      << "<quality shadowsize=\"0\" offsamples=\"0\"/><headlight ambient=\"0.4 0.4 0.4\" diffuse=\"0.6 0.6 "
         "0.6\" specular=\"0 0 0\"/>"
      << "</visual>\n<asset>\n"
      << assets.str() << "</asset>\n<worldbody>\n"
      << "<body name=\"camera\" mocap=\"true\"><camera name=\"optical\" fovy=\"" << fovy
      << "\" quat=\"0 1 0 0\"/></body>\n"  // MuJoCo's camera frame = C turned by pi about x
      << bodies.str() << "</worldbody>\n</mujoco>\n";
  addFile(files, "scene.xml", xml.str());
  std::string error;
  m = files.compile("scene.xml", error);
  if (!m) throw Error("MujocoRenderer: MuJoCo could not compile the scene: " + error);
  meshes = list.size();
}

MujocoRenderer::MujocoRenderer(const PinholeCamerad& camera, const std::vector<const TriangleMesh*>& meshes,
                               const MujocoRendererConfig& config, const BackgroundPlane* plane) {
  const CameraIntrinsics& in = camera.intrinsics();
  bool distorted = false;
  for (double k : in.distortion) distorted = distorted || k != 0.0;
  require(std::abs(in.fx - in.fy) <= 1e-9 * in.fy && std::abs(in.cx - 0.5 * (in.width - 1)) <= 1e-9 &&
              std::abs(in.cy - 0.5 * (in.height - 1)) <= 1e-9 && !distorted,
          "MujocoRenderer: MuJoCo's camera needs fx = fy, the principal point at the centre ((w - 1) / 2, "
          "(h - 1) / 2) and no distortion; got fx ",
          in.fx, ", fy ", in.fy, ", cx ", in.cx, ", cy ", in.cy);
  require(config.near > 0 && config.far > config.near, "MujocoRenderer: need 0 < near < far, got ",
          config.near, ", ", config.far);
  for (const TriangleMesh* mesh : meshes)
    require(mesh && mesh->triangleCount() > 0 && mesh->normals.cols() == mesh->vertices.cols(),
            "MujocoRenderer: every mesh must have triangles and a normal per vertex");
  if (plane)
    require(plane->normal_W.norm() > 0 && plane->tile_size > 0,
            "MujocoRenderer: the plane needs a normal and tile_size > 0");
  impl_ = std::make_unique<Impl>(camera, meshes, config, plane);
}

MujocoRenderer::~MujocoRenderer() = default;

void MujocoRenderer::render(const SE3d& X_WC, const std::vector<SE3d>& X_WO, cv::Mat& color, cv::Mat& depth) {
  Impl& s = *impl_;
  require(X_WO.size() == s.meshes, "MujocoRenderer::render: ", s.meshes, " poses needed, got ", X_WO.size());
  s.egl.makeCurrent();
  auto place = [&s](int mocap, const SE3d& X) {
    Eigen::Map<Eigen::Vector3d>(s.d->mocap_pos + 3 * mocap) = X.translation();
    Eigen::Map<Eigen::Vector4d>(s.d->mocap_quat + 4 * mocap) = mujocoQuaternion(X.rotationMatrix());
  };
  place(0, X_WC);
  for (std::size_t i = 0; i < X_WO.size(); ++i) place(int(i) + 1, X_WO[i]);
  mj_kinematics(s.m, s.d);
  mj_camlight(s.m, s.d);
  const CameraIntrinsics& in = s.camera.intrinsics();
  const mjrRect viewport{0, 0, in.width, in.height};
  mjv_updateScene(s.m, s.d, &s.option, nullptr, &s.view, mjCAT_ALL, &s.scene);
  mjr_render(viewport, &s.scene, &s.context);
  s.rgb.resize(3 * std::size_t(in.width) * std::size_t(in.height));
  s.z.resize(std::size_t(in.width) * std::size_t(in.height));
  mjr_readPixels(s.rgb.data(), s.z.data(), viewport, &s.context);
  s.egl.release();
  // OpenGL's rows run bottom to top.
  color.create(in.height, in.width, CV_8UC3);
  depth.create(in.height, in.width, CV_32F);
  const double n = s.config.near, f = s.config.far;
  for (int r = 0; r < in.height; ++r) {
    const std::size_t row = std::size_t(in.height - 1 - r) * std::size_t(in.width);
    auto* bgr = color.ptr<cv::Vec3b>(r);
    auto* metres = depth.ptr<float>(r);
    for (int c = 0; c < in.width; ++c) {
      const unsigned char* p = &s.rgb[3 * (row + std::size_t(c))];
      bgr[c] = cv::Vec3b(p[2], p[1], p[0]);
      const double z = s.z[row + std::size_t(c)];
      metres[c] = z >= 1.0 ? 0.0f : float(n / (1.0 - z * (1.0 - n / f)));
    }
  }
}

}  // namespace poseservo
