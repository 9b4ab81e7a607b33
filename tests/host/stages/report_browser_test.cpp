// The report's viewer in a real browser: a small skinned, animated glb (a box on two joints, the
// upper joint turning 0° → 90° about Z over 2 s; written here with tinygltf, not by the exporter),
// a report around it, report.html opened in headless Chromium (SwiftShader WebGL) at two fixed
// times (?t=..&freeze=1&viewer=only&size=640x480), each screenshot's silhouette compared with our
// rasterizer's render of the same skinned box through three.js's own camera (the page logs its projection and
// view matrices): IoU ≥ 0.95 at both times, the two times differ (it plays), the page logs no
// error or warning and says it is ready (and a broken glb is an error it sees). Chromium missing
// is a failure, not a skip.
//
// three.js → our camera (render/camera.hpp, OpenCV axes, pixel centres at integers):
//   x_c = D (V_R X + V_t), D = diag(1, −1, −1)      (GL eye space looks down −z with y up)
//   u = (W/2) P00 x_c/z_c + W/2 − 1/2 − (W/2) P02,   v = (H/2) P11 y_c/z_c + H/2 − 1/2 + (H/2) P12
// since NDC x = −1 is the left edge of pixel 0 and NDC y = +1 the top edge of row 0.
#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "geometry/io/image_io.hpp"
#include "host/stages/report.hpp"
#include "render/camera.hpp"
#include "render/rasterizer.hpp"
#include "tests/support/test_context.hpp"

namespace fs = std::filesystem;
using namespace ctrlavatar;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kBendY = 0.5;     // the upper joint's height
constexpr double kDuration = 2.0;  // seconds for 0° → 90°
constexpr int kWidth = 640, kHeight = 480;

// The box: x, z in ±0.1, y in [0, 1], 10 rings of 4 corners, capped; weights blend from the
// lower joint to the upper between y = 0.4 and 0.6.
struct BoxMesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<float> upper_weight;  // weight of joint 1 (joint 0 has 1 − it)
  std::vector<uint16_t> triangles;
};

BoxMesh make_box() {
  BoxMesh box;
  const int rings = 10;
  const float corners[4][2] = {{-0.1f, -0.1f}, {0.1f, -0.1f}, {0.1f, 0.1f}, {-0.1f, 0.1f}};
  for (int r = 0; r <= rings; ++r) {
    const float y = static_cast<float>(r) / rings;
    for (const auto& c : corners) {
      box.positions.emplace_back(c[0], y, c[1]);
      box.upper_weight.push_back(std::clamp((y - 0.4f) / 0.2f, 0.0f, 1.0f));
    }
  }
  auto quad = [&](int a, int b, int c, int d) {  // counter-clockwise seen from outside
    for (int i : {a, b, c, a, c, d}) box.triangles.push_back(static_cast<uint16_t>(i));
  };
  for (int r = 0; r < rings; ++r)
    for (int k = 0; k < 4; ++k) {
      const int a = 4 * r + k, b = 4 * r + (k + 1) % 4;
      quad(a, b, b + 4, a + 4);
    }
  quad(0, 3, 2, 1);                                              // bottom, facing −y
  quad(4 * rings, 4 * rings + 1, 4 * rings + 2, 4 * rings + 3);  // top, facing +y
  return box;
}

double bend_angle(double t) { return 0.5 * kPi * std::clamp(t / kDuration, 0.0, 1.0); }

// LBS as three.js does it: v' = Σ w_j (joint_j world) (inverse bind_j) v; joint 0 is the identity,
// joint 1 is T(0, 0.5, 0) Rz(a) with inverse bind T(0, −0.5, 0).
std::vector<float> skinned_positions(const BoxMesh& box, double t) {
  const Eigen::Affine3d upper = Eigen::Translation3d(0, kBendY, 0) *
                                Eigen::AngleAxisd(bend_angle(t), Eigen::Vector3d::UnitZ()) *
                                Eigen::Translation3d(0, -kBendY, 0);
  std::vector<float> out;
  for (size_t i = 0; i < box.positions.size(); ++i) {
    const Eigen::Vector3d v = box.positions[i].cast<double>();
    const double w = box.upper_weight[i];
    const Eigen::Vector3d p = (1 - w) * v + w * (upper * v);
    for (int k = 0; k < 3; ++k) out.push_back(static_cast<float>(p[k]));
  }
  return out;
}

template <typename T>
int add_accessor(tinygltf::Model& m, const std::vector<T>& data, int component, int type, size_t count,
                 int target = 0, std::vector<double> min = {}, std::vector<double> max = {}) {
  tinygltf::Buffer& buffer = m.buffers[0];
  while (buffer.data.size() % 4) buffer.data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buffer.data.size();
  view.byteLength = data.size() * sizeof(T);
  view.target = target;
  const auto* bytes = reinterpret_cast<const unsigned char*>(data.data());
  buffer.data.insert(buffer.data.end(), bytes, bytes + view.byteLength);
  m.bufferViews.push_back(view);
  tinygltf::Accessor a;
  a.bufferView = static_cast<int>(m.bufferViews.size() - 1);
  a.componentType = component;
  a.type = type;
  a.count = count;
  a.minValues = std::move(min);
  a.maxValues = std::move(max);
  m.accessors.push_back(a);
  return static_cast<int>(m.accessors.size() - 1);
}

void write_skinned_box_glb(const BoxMesh& box, const fs::path& path) {
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "ctrlavatar report_browser_test";
  m.buffers.resize(1);
  const size_t n = box.positions.size();
  std::vector<float> positions, normals;
  for (const auto& p : box.positions) {
    positions.insert(positions.end(), {p.x(), p.y(), p.z()});
    const Eigen::Vector3f out = Eigen::Vector3f(p.x(),
                                                p.y() <= 0   ? -0.5f
                                                : p.y() >= 1 ? 0.5f
                                                             : 0.0f,
                                                p.z())
                                    .normalized();
    normals.insert(normals.end(), {out.x(), out.y(), out.z()});
  }
  std::vector<uint8_t> joints;
  std::vector<float> weights;
  for (size_t i = 0; i < n; ++i) {
    joints.insert(joints.end(), {0, 1, 0, 0});
    weights.insert(weights.end(), {1 - box.upper_weight[i], box.upper_weight[i], 0, 0});
  }
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = add_accessor(m, positions, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3,
                                             n, TINYGLTF_TARGET_ARRAY_BUFFER, {-0.1, 0, -0.1}, {0.1, 1, 0.1});
  prim.attributes["NORMAL"] = add_accessor(m, normals, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n,
                                           TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["JOINTS_0"] = add_accessor(m, joints, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                             TINYGLTF_TYPE_VEC4, n, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["WEIGHTS_0"] = add_accessor(m, weights, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4,
                                              n, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.indices = add_accessor(m, box.triangles, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, TINYGLTF_TYPE_SCALAR,
                              box.triangles.size(), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  tinygltf::Material material;
  material.name = "red";
  material.pbrMetallicRoughness.baseColorFactor = {0.8, 0.1, 0.1, 1.0};
  material.pbrMetallicRoughness.metallicFactor = 0.0;
  m.materials.push_back(material);
  prim.material = 0;
  tinygltf::Mesh mesh;
  mesh.name = "box";
  mesh.primitives.push_back(prim);
  m.meshes.push_back(mesh);

  tinygltf::Node root, bend, body;
  root.name = "root";
  root.children = {1};
  bend.name = "bend";
  bend.translation = {0, kBendY, 0};
  body.name = "body";
  body.mesh = 0;
  body.skin = 0;
  m.nodes = {root, bend, body};
  const std::vector<float> inverse_bind = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0,
                                           0, 1,  // joint 0
                                           1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -static_cast<float>(kBendY),
                                           0, 1};  // joint 1
  tinygltf::Skin skin;
  skin.joints = {0, 1};
  skin.skeleton = 0;
  skin.inverseBindMatrices =
      add_accessor(m, inverse_bind, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_MAT4, 2);
  m.skins.push_back(skin);

  const float s = static_cast<float>(std::sin(kPi / 4)), c = static_cast<float>(std::cos(kPi / 4));
  const std::vector<float> times = {0.0f, static_cast<float>(kDuration)},
                           rotations = {0, 0, 0, 1, 0, 0, s, c};
  tinygltf::AnimationSampler sampler;
  sampler.input =
      add_accessor(m, times, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, 2, 0, {0.0}, {kDuration});
  sampler.output = add_accessor(m, rotations, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, 2);
  sampler.interpolation = "LINEAR";
  tinygltf::AnimationChannel channel;
  channel.sampler = 0;
  channel.target_node = 1;
  channel.target_path = "rotation";
  tinygltf::Animation animation;
  animation.name = "bend";
  animation.samplers.push_back(sampler);
  animation.channels.push_back(channel);
  m.animations.push_back(animation);

  tinygltf::Scene scene;
  scene.nodes = {0, 2};
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  fs::create_directories(path.parent_path());
  tinygltf::TinyGLTF writer;
  ASSERT_TRUE(writer.WriteGltfSceneToFile(&m, path.string(), true, true, false, true)) << path;
}

// The browser's chromium, or empty.
std::string find_chromium() {
  if (const char* env = std::getenv("CTRLAVATAR_CHROMIUM")) return env;
  for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"})
    if (fs::exists(p)) return p;
  return {};
}

struct BrowserShot {
  geometry::RgbImage image;
  std::string log;
  nlohmann::json camera;  // the page's CTRLAVATAR_VIEWER_CAMERA object
};

BrowserShot screenshot(const std::string& chromium, const fs::path& html, double t, const fs::path& work) {
  BrowserShot shot;
  const fs::path png = work / ("shot_" + std::to_string(static_cast<int>(t * 1000)) + ".png");
  const fs::path log = work / ("shot_" + std::to_string(static_cast<int>(t * 1000)) + ".log");
  std::ostringstream cmd;
  // Its own profile (tests run side by side), no sandbox (CI runs as root), SwiftShader WebGL,
  // virtual time so the screenshot waits for the page's scripts and the glb's promises.
  cmd << "timeout 90 '" << chromium
      << "' --headless --no-sandbox --disable-gpu-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader"
      << " --user-data-dir='" << (work / "profile").string()
      << "' --no-first-run --hide-scrollbars --enable-logging=stderr --v=0"
      << " --window-size=" << kWidth << "," << kHeight << " --virtual-time-budget=10000 --screenshot='"
      << png.string() << "' 'file://" << html.string() << "?t=" << t
      << "&freeze=1&viewer=only&size=" << kWidth << "x" << kHeight << "' > '" << log.string() << "' 2>&1";
  const int status = std::system(cmd.str().c_str());
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  shot.log = s.str();
  EXPECT_EQ(status, 0) << cmd.str() << "\n" << shot.log;
  if (!fs::exists(png)) return shot;
  shot.image = geometry::read_rgb_image(png);
  if (const char* keep = std::getenv("CTRLAVATAR_KEEP_SHOTS")) {  // for a person looking at a failure
    fs::create_directories(keep);
    fs::copy_file(png, fs::path(keep) / png.filename(), fs::copy_options::overwrite_existing);
    fs::copy_file(html, fs::path(keep) / "report.html", fs::copy_options::overwrite_existing);
  }
  const std::string marker = "CTRLAVATAR_VIEWER_CAMERA ";
  const size_t at = shot.log.find(marker);
  if (at != std::string::npos) {
    // The console line is quoted by Chromium: "CTRLAVATAR_VIEWER_CAMERA {...}", source: ...
    const size_t begin = at + marker.size(), end = shot.log.find("}\"", begin);
    shot.camera = nlohmann::json::parse(shot.log.substr(begin, end + 1 - begin), nullptr, false);
  }
  return shot;
}

// Our camera from three.js's column-major projection P and view V (see the top of the file).
render::Camera camera_from_three(const nlohmann::json& j) {
  const std::vector<double> p = j.at("projection").get<std::vector<double>>(),
                            v = j.at("view").get<std::vector<double>>();
  render::Camera cam;
  cam.name = "three";
  cam.projection = render::Projection::Perspective;
  cam.width = j.at("width").get<int>();
  cam.height = j.at("height").get<int>();
  const double w = cam.width / 2.0, h = cam.height / 2.0;
  cam.fx = w * p[0];
  cam.fy = h * p[5];
  cam.cx = w - 0.5 - w * p[8];
  cam.cy = h - 0.5 + h * p[9];
  const Eigen::Matrix3d D = Eigen::Vector3d(1, -1, -1).asDiagonal();
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = v[static_cast<size_t>(c * 4 + r)];
  cam.R = D * R;
  cam.t = D * Eigen::Vector3d(v[12], v[13], v[14]);
  cam.near = 1e-3;
  cam.validate();
  return cam;
}

std::vector<uint8_t> browser_silhouette(const geometry::RgbImage& image) {
  std::vector<uint8_t> mask(static_cast<size_t>(image.width) * static_cast<size_t>(image.height));
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      int diff = 0;
      for (int c = 0; c < 3; ++c)
        diff = std::max(diff, std::abs(int(image.at(x, y, c)) - 240));  // background #f0f0f0
      mask[static_cast<size_t>(y) * static_cast<size_t>(image.width) + static_cast<size_t>(x)] = diff > 24;
    }
  return mask;
}

std::vector<uint8_t> our_silhouette(const BoxMesh& box, double t, const render::Camera& cam) {
  render::RasterMesh mesh;
  mesh.positions = skinned_positions(box, t);
  for (uint16_t i : box.triangles) mesh.triangles.push_back(i);
  mesh.channels = 1;
  mesh.attributes.assign(box.positions.size(), 1.0f);
  render::Rasterizer raster(test::context());
  raster.set_mesh(mesh);
  const render::RasterImages images = raster.render({cam}, {0.0f});
  std::vector<uint8_t> mask(images.ids.size());
  for (size_t i = 0; i < mask.size(); ++i) mask[i] = images.ids[i] >= 0;
  return mask;
}

double iou(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  size_t both = 0, either = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    both += a[i] && b[i];
    either += a[i] || b[i];
  }
  return either ? static_cast<double>(both) / static_cast<double>(either) : 0.0;
}

size_t area(const std::vector<uint8_t>& m) {
  size_t n = 0;
  for (uint8_t v : m) n += v;
  return n;
}

}  // namespace

TEST(ReportBrowser, ViewerMatchesOurRasterizerAndPlays) {
  const std::string chromium = find_chromium();
  ASSERT_FALSE(chromium.empty())
      << "no chromium (apt-get install chromium, or set CTRLAVATAR_CHROMIUM): the viewer cannot be checked";
  ASSERT_TRUE(fs::is_regular_file("/usr/share/javascript/three/three.min.js"))
      << "no three.js (apt-get install libjs-three)";

  const fs::path dir = test::temp_dir("report_browser");
  const BoxMesh box = make_box();
  write_skinned_box_glb(box, dir / "demo/export/avatar.glb");
  ReportRequest request;
  request.dir = dir / "demo";
  const ReportSummary summary = write_report(request);
  ASSERT_TRUE(summary.viewer);

  std::vector<std::vector<uint8_t>> browser;
  for (double t : {0.5, 1.5}) {
    SCOPED_TRACE("t = " + std::to_string(t));
    const BrowserShot shot = screenshot(chromium, summary.html, t, dir);
    EXPECT_NE(shot.log.find("CTRLAVATAR_VIEWER_READY"), std::string::npos) << shot.log;
    EXPECT_EQ(shot.log.find("CTRLAVATAR_VIEWER_ERROR"), std::string::npos) << shot.log;
    EXPECT_EQ(shot.log.find("Uncaught"), std::string::npos) << shot.log;
    EXPECT_EQ(shot.log.find("CTRLAVATAR_VIEWER_WARNING"), std::string::npos) << shot.log;
    ASSERT_EQ(shot.image.width, kWidth);
    ASSERT_EQ(shot.image.height, kHeight);
    ASSERT_TRUE(shot.camera.is_object()) << "the page logged no camera:\n" << shot.log;
    EXPECT_EQ(shot.camera.at("width").get<int>(), kWidth);
    EXPECT_EQ(shot.camera.at("height").get<int>(), kHeight);
    EXPECT_NEAR(shot.camera.at("time").get<double>(), t, 1e-6);
    EXPECT_NEAR(shot.camera.at("duration").get<double>(), kDuration, 1e-6);

    const std::vector<uint8_t> seen = browser_silhouette(shot.image);
    const std::vector<uint8_t> ours = our_silhouette(box, t, camera_from_three(shot.camera));
    EXPECT_GT(area(ours), 5000u) << "the box is too small in the frame to compare";
    const double overlap = iou(seen, ours);
    EXPECT_GE(overlap, 0.95) << "browser " << area(seen) << " px, ours " << area(ours) << " px";
    std::cout << "t = " << t << ": IoU " << overlap << " (browser " << area(seen) << " px, ours "
              << area(ours) << " px)\n";
    // The same mesh in its rest pose is a different silhouette: the comparison sees the pose.
    EXPECT_LT(iou(seen, our_silhouette(box, 0.0, camera_from_three(shot.camera))), 0.9);
    browser.push_back(seen);
  }
  const double between = iou(browser[0], browser[1]);
  std::cout << "IoU between t = 0.5 and t = 1.5: " << between << '\n';
  EXPECT_LT(between, 0.9) << "the two times look the same: the animation does not play";
}

TEST(ReportBrowser, ABrokenGlbIsAVisibleError) {
  // The error check above can fail: a glb with the right magic and no JSON chunk is reported.
  const std::string chromium = find_chromium();
  ASSERT_FALSE(chromium.empty()) << "no chromium (apt-get install chromium, or set CTRLAVATAR_CHROMIUM)";
  const fs::path dir = test::temp_dir("report_browser_broken");
  fs::create_directories(dir / "demo/export");
  std::ofstream(dir / "demo/export/avatar.glb", std::ios::binary)
      << std::string("glTF\x02\0\0\0\x20\0\0\0", 12) << "not a chunk at all..";
  ReportRequest request;
  request.dir = dir / "demo";
  const ReportSummary summary = write_report(request);
  ASSERT_TRUE(summary.viewer);
  const BrowserShot shot = screenshot(chromium, summary.html, 0.5, dir);
  EXPECT_NE(shot.log.find("CTRLAVATAR_VIEWER_ERROR the glb did not load"), std::string::npos) << shot.log;
  EXPECT_EQ(shot.log.find("CTRLAVATAR_VIEWER_READY"), std::string::npos) << shot.log;
}
