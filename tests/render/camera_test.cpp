// Cameras: the OpenCV axes, the reference's four orthographic views, the turntable, projection
// against rays, and clear errors for bad cameras.
#include <gtest/gtest.h>

#include <cmath>

#include "render/camera.hpp"

using namespace ctrlavatar::render;
using Eigen::Vector3d;

TEST(Camera, ReferenceViewsFaceTheSubjectFromFrontBackLeftRight) {
  const Vector3d c(0.1, 0.9, -0.2);
  const auto v = reference_views(c, 800);
  ASSERT_EQ(v.size(), 4u);
  EXPECT_EQ(v[0].name, "front");
  EXPECT_EQ(v[1].name, "back");
  EXPECT_EQ(v[2].name, "left");
  EXPECT_EQ(v[3].name, "right");
  const Vector3d dirs[4] = {Vector3d::UnitZ(), -Vector3d::UnitZ(), Vector3d::UnitX(), -Vector3d::UnitX()};
  for (int k = 0; k < 4; ++k) {
    const Camera& cam = v[k];
    EXPECT_NO_THROW(cam.validate());
    EXPECT_EQ(cam.projection, Projection::Orthographic);
    // The camera sits on the view's side and looks at the centre (+z forward).
    EXPECT_LT((cam.position() - (c + 10.0 * dirs[k])).norm(), 1e-12);
    EXPECT_NEAR(cam.to_camera(c).z(), 10.0, 1e-12);
    // The centre is the image centre; ±1 m spans the image exactly (u from -0.5 to 799.5).
    const Eigen::Vector2d uc = cam.project(cam.to_camera(c));
    EXPECT_NEAR(uc.x(), 399.5, 1e-9);
    EXPECT_NEAR(uc.y(), 399.5, 1e-9);
    EXPECT_NEAR(cam.project(cam.to_camera(c + Vector3d(0, 1, 0))).y(), -0.5, 1e-9);  // up is the top row
    EXPECT_NEAR(cam.project(cam.to_camera(c - Vector3d(0, 1, 0))).y(), 799.5, 1e-9);
  }
  // Front: the subject's left (+X) is on the image's right; back: on its left.
  EXPECT_NEAR(v[0].project(v[0].to_camera(c + Vector3d::UnitX())).x(), 799.5, 1e-9);
  EXPECT_NEAR(v[1].project(v[1].to_camera(c + Vector3d::UnitX())).x(), -0.5, 1e-9);
  // Left view (from +X): the subject's front (+Z) is on the image's left.
  EXPECT_NEAR(v[2].project(v[2].to_camera(c + Vector3d::UnitZ())).x(), -0.5, 1e-9);
  EXPECT_NEAR(v[3].project(v[3].to_camera(c + Vector3d::UnitZ())).x(), 799.5, 1e-9);
}

TEST(Camera, TurntableOfFourIsFrontLeftBackRight) {
  TurntableOptions o;
  o.views = 4;
  o.distance = 2.5;
  const Vector3d c(0, 1, 0);
  const auto t = turntable(c, o);
  ASSERT_EQ(t.size(), 4u);
  const Vector3d expect[4] = {Vector3d(0, 1, 2.5), Vector3d(2.5, 1, 0), Vector3d(0, 1, -2.5),
                              Vector3d(-2.5, 1, 0)};
  for (int k = 0; k < 4; ++k) {
    EXPECT_LT((t[k].position() - expect[k]).norm(), 1e-12) << k;
    EXPECT_NEAR(t[k].project(t[k].to_camera(c)).x(), 255.5, 1e-9);
  }
  EXPECT_THROW(turntable(c, TurntableOptions{0}), std::invalid_argument);
}

TEST(Camera, PerspectiveProjectionMatchesItsRays) {
  Camera cam = perspective_camera(97, 83, 47.0, Vector3d(0.3, 1.2, 2.0), Vector3d(0, 1, 0));
  // OpenCV: fy = (H/2)/tan(fov/2), principal point at the centre.
  EXPECT_NEAR(cam.fy, 41.5 / std::tan(23.5 * M_PI / 180.0), 1e-9);
  EXPECT_NEAR(cam.cx, 48.0, 1e-12);
  for (double u : {-0.5, 13.25, 96.5})
    for (double v : {0.0, 40.0, 82.5}) {
      Vector3d o, d;
      cam.ray(u, v, o, d);
      EXPECT_NEAR(d.norm(), 1.0, 1e-12);
      const Eigen::Vector2d p = cam.project(cam.to_camera(o + 1.7 * d));
      EXPECT_NEAR(p.x(), u, 1e-9);
      EXPECT_NEAR(p.y(), v, 1e-9);
      EXPECT_GT(cam.to_camera(o + 1.7 * d).z(), 0.0);
    }
  // Orthographic rays are parallel to +z and land where they started.
  const Camera ortho = reference_views(Vector3d::Zero(), 64)[1];
  Vector3d o, d;
  ortho.ray(10.0, 20.0, o, d);
  const Eigen::Vector2d p = ortho.project(ortho.to_camera(o + 3.0 * d));
  EXPECT_NEAR(p.x(), 10.0, 1e-9);
  EXPECT_NEAR(p.y(), 20.0, 1e-9);
  EXPECT_LT((d - ortho.R.row(2).transpose()).norm(), 1e-12);
}

TEST(Camera, BadCamerasSayWhatIsWrong) {
  Camera c = perspective_camera(64, 64, 40.0, Vector3d(0, 0, 3), Vector3d::Zero());
  c.name = "cam7";
  c.near = 0.0;
  try {
    c.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("camera 'cam7': near"), std::string::npos) << e.what();
  }
  c.near = 0.01;
  c.R(0, 0) = 2.0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.R.setIdentity();
  c.width = 0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.width = 64;
  c.fx = NAN;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  EXPECT_THROW(look_at_rotation(Vector3d(0, 3, 0), Vector3d::Zero(), Vector3d::UnitY()),
               std::invalid_argument);
}

TEST(Camera, JsonRoundTripAndErrorsNameTheField) {
  for (const Camera& c : {reference_views(Vector3d(0, 1, 0), 800)[2],
                          perspective_camera(97, 83, 47.0, Vector3d(0.3, 1.2, 2.0), Vector3d(0, 1, 0))}) {
    const Camera back = camera_from_json(camera_to_json(c), "cams.json");
    EXPECT_EQ(back.name, c.name);
    EXPECT_EQ(back.projection, c.projection);
    EXPECT_EQ(back.width, c.width);
    EXPECT_EQ(back.height, c.height);
    EXPECT_EQ(back.fx, c.fx);
    EXPECT_EQ(back.cy, c.cy);
    EXPECT_EQ(back.R, c.R);
    EXPECT_EQ(back.t, c.t);
    EXPECT_EQ(back.near, c.near);
  }
  auto j = camera_to_json(reference_views(Vector3d::Zero(), 64)[0]);
  auto message = [](const nlohmann::json& x) {
    try {
      camera_from_json(x, "cams.json[0]");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  auto bad = j;
  bad.erase("fx");
  EXPECT_EQ(message(bad), "cams.json[0]: fx: missing");
  bad = j;
  bad["R"] = {1, 0, 0};
  EXPECT_EQ(message(bad), "cams.json[0]: R: not an array of 9 numbers");
  bad = j;
  bad["projection"] = "fisheye";
  EXPECT_NE(message(bad).find("cams.json[0]: projection"), std::string::npos);
  bad = j;
  bad["width"] = -4;
  EXPECT_NE(message(bad).find("cams.json[0]: camera 'front': size"), std::string::npos) << message(bad);
}
