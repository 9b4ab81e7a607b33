// Cameras: see camera.hpp for the conventions.
#include "render/camera.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace ctrlavatar::render {

namespace {
constexpr double kPi = 3.14159265358979323846;

void fail(const Camera& c, const std::string& field, const std::string& problem) {
  throw std::invalid_argument("camera '" + c.name + "': " + field + ": " + problem);
}
}  // namespace

Eigen::Vector2d Camera::project(const Eigen::Vector3d& p) const {
  if (projection == Projection::Perspective) return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
  return {fx * p.x() + cx, fy * p.y() + cy};
}

void Camera::ray(double u, double v, Eigen::Vector3d& origin, Eigen::Vector3d& direction) const {
  const Eigen::Matrix3d Rt = R.transpose();
  if (projection == Projection::Perspective) {
    origin = position();
    direction = (Rt * Eigen::Vector3d((u - cx) / fx, (v - cy) / fy, 1.0)).normalized();
  } else {
    origin = Rt * (Eigen::Vector3d((u - cx) / fx, (v - cy) / fy, 0.0) - t);
    direction = Rt.col(2);
  }
}

void Camera::validate() const {
  if (width <= 0 || height <= 0)
    fail(*this, "size", std::to_string(width) + "x" + std::to_string(height) + " is empty");
  if (width > 16384 || height > 16384) fail(*this, "size", "over 16384 pixels a side");
  for (double v : {fx, fy, cx, cy, near})
    if (!std::isfinite(v)) fail(*this, "intrinsics", "not finite");
  if (!(fx > 0) || !(fy > 0)) fail(*this, "fx/fy", "must be positive");
  if (!R.allFinite() || !t.allFinite()) fail(*this, "pose", "not finite");
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 || R.determinant() < 0)
    fail(*this, "R", "not a rotation");
  if (projection == Projection::Perspective && !(near > 0))
    fail(*this, "near", "must be > 0 for perspective");
}

Eigen::Matrix3d look_at_rotation(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                                 const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();  // forward
  Eigen::Vector3d x = z.cross(up);                        // right (y = z × x then points down)
  if (!(x.norm() > 1e-12)) throw std::invalid_argument("look_at: the view direction is parallel to up");
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = z.transpose();
  return R;
}

Camera perspective_camera(int width, int height, double fov_y_degrees, const Eigen::Vector3d& eye,
                          const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  Camera c;
  c.projection = Projection::Perspective;
  c.width = width, c.height = height;
  c.fy = c.fx = 0.5 * height / std::tan(0.5 * fov_y_degrees * kPi / 180.0);
  c.cx = 0.5 * (width - 1), c.cy = 0.5 * (height - 1);
  c.R = look_at_rotation(eye, target, up);
  c.t = -c.R * eye;
  return c;
}

Camera orthographic_camera(int width, int height, double half_width, const Eigen::Vector3d& eye,
                           const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  Camera c;
  c.projection = Projection::Orthographic;
  c.width = width, c.height = height;
  c.fy = c.fx = 0.5 * width / half_width;  // 2·half_width metres over `width` pixels
  c.cx = 0.5 * (width - 1), c.cy = 0.5 * (height - 1);
  c.R = look_at_rotation(eye, target, up);
  c.t = -c.R * eye;
  c.near = 0.0;
  return c;
}

std::vector<Camera> reference_views(const Eigen::Vector3d& centre, int resolution, double half_window,
                                    double distance) {
  const std::pair<const char*, Eigen::Vector3d> dirs[] = {{"front", Eigen::Vector3d::UnitZ()},
                                                          {"back", -Eigen::Vector3d::UnitZ()},
                                                          {"left", Eigen::Vector3d::UnitX()},
                                                          {"right", -Eigen::Vector3d::UnitX()}};
  std::vector<Camera> out;
  for (const auto& [name, d] : dirs) {
    Camera c = orthographic_camera(resolution, resolution, half_window, centre + distance * d, centre);
    c.name = name;
    out.push_back(c);
  }
  return out;
}

std::vector<Camera> turntable(const Eigen::Vector3d& centre, const TurntableOptions& o) {
  if (o.views <= 0) throw std::invalid_argument("turntable: views must be positive");
  std::vector<Camera> out;
  const double el = o.elevation_degrees * kPi / 180.0;
  for (int k = 0; k < o.views; ++k) {
    const double az = 2.0 * kPi * k / o.views;
    const Eigen::Vector3d d(std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el));
    const Eigen::Vector3d eye = centre + o.distance * d;
    Camera c = o.projection == Projection::Perspective
                   ? perspective_camera(o.width, o.height, o.fov_y_degrees, eye, centre)
                   : orthographic_camera(o.width, o.height, o.half_window, eye, centre);
    char name[32];
    std::snprintf(name, sizeof name, "turntable_%02d", k);
    c.name = name;
    out.push_back(c);
  }
  return out;
}

nlohmann::json camera_to_json(const Camera& c) {
  nlohmann::json j;
  j["name"] = c.name;
  j["projection"] = c.projection == Projection::Perspective ? "perspective" : "orthographic";
  j["width"] = c.width, j["height"] = c.height;
  j["fx"] = c.fx, j["fy"] = c.fy, j["cx"] = c.cx, j["cy"] = c.cy;
  j["R"] = std::vector<double>{c.R(0, 0), c.R(0, 1), c.R(0, 2), c.R(1, 0), c.R(1, 1),
                               c.R(1, 2), c.R(2, 0), c.R(2, 1), c.R(2, 2)};
  j["t"] = std::vector<double>{c.t.x(), c.t.y(), c.t.z()};
  j["near"] = c.near;
  return j;
}

Camera camera_from_json(const nlohmann::json& j, const std::string& where) {
  auto field = [&](const char* key) -> const nlohmann::json& {
    if (!j.is_object() || !j.contains(key)) throw std::invalid_argument(where + ": " + key + ": missing");
    return j.at(key);
  };
  auto number = [&](const char* key) {
    const auto& v = field(key);
    if (!v.is_number()) throw std::invalid_argument(where + ": " + key + ": not a number");
    return v.get<double>();
  };
  auto numbers = [&](const char* key, size_t n) {
    const auto& v = field(key);
    if (!v.is_array() || v.size() != n)
      throw std::invalid_argument(where + ": " + key + ": not an array of " + std::to_string(n) + " numbers");
    std::vector<double> out;
    for (const auto& x : v) {
      if (!x.is_number()) throw std::invalid_argument(where + ": " + key + ": not an array of numbers");
      out.push_back(x.get<double>());
    }
    return out;
  };
  auto integer = [&](const char* key) {
    const auto& v = field(key);
    if (!v.is_number_integer()) throw std::invalid_argument(where + ": " + key + ": not an integer");
    return v.get<int>();
  };
  Camera c;
  if (j.is_object() && j.contains("name")) {
    if (!j.at("name").is_string()) throw std::invalid_argument(where + ": name: not a string");
    c.name = j.at("name").get<std::string>();
  }
  const auto& proj = field("projection");
  if (proj == "perspective") {
    c.projection = Projection::Perspective;
  } else if (proj == "orthographic") {
    c.projection = Projection::Orthographic;
  } else {
    throw std::invalid_argument(where + ": projection: not \"perspective\" or \"orthographic\"");
  }
  c.width = integer("width"), c.height = integer("height");
  c.fx = number("fx"), c.fy = number("fy"), c.cx = number("cx"), c.cy = number("cy");
  const auto R = numbers("R", 9), t = numbers("t", 3);
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) c.R(r, k) = R[3 * r + k];
  c.t = Eigen::Vector3d(t[0], t[1], t[2]);
  c.near = number("near");
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(where + ": " + e.what());
  }
  return c;
}

}  // namespace ctrlavatar::render
