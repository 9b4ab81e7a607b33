#pragma once
// Cameras shared by the rasterizer, the stages, the CLI and the report.
//
// Convention (OpenCV): a world point X maps to camera coordinates x_c = R X + t (world-to-camera),
// with x_c.x to the right of the image, x_c.y down, x_c.z forward (along the viewing direction).
// Pixel coordinates are (u, v) with u to the right and v down; pixel (i, j) (column i, row j) has
// its centre at u = i, v = j (OpenCV: integer centres, so the image spans [-0.5, W-0.5]).
//   Perspective:  u = fx x_c.x / x_c.z + cx,   v = fy x_c.y / x_c.z + cy
//   Orthographic: u = fx x_c.x + cx,           v = fy x_c.y + cy        (fx, fy in pixels per metre)
// Depth is x_c.z for both; points with x_c.z < near are clipped (both kinds).
//
// World is Y-up and the subject faces +Z (as the preview assumes): the reference's four texture
// views look at the subject's centre from +Z (front), -Z (back), +X (the subject's left) and -X
// (its right), orthographic with a window of ±half_window metres around the centre.
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace ctrlavatar::render {

enum class Projection { Orthographic, Perspective };

struct Camera {
  std::string name;  // "front", "turntable_03", ... (file names, report rows)
  Projection projection = Projection::Perspective;
  int width = 0, height = 0;  // pixels
  double fx = 1, fy = 1, cx = 0, cy = 0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // world-to-camera rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // world-to-camera translation
  double near = 1e-3;                               // metres along +z; > 0 for perspective

  Eigen::Vector3d to_camera(const Eigen::Vector3d& world) const { return R * world + t; }
  // Pixel coordinates of a camera-space point (no clipping; perspective needs z != 0).
  Eigen::Vector2d project(const Eigen::Vector3d& camera_point) const;
  // The camera's centre in world coordinates (for orthographic: the centre of the image plane).
  Eigen::Vector3d position() const { return -R.transpose() * t; }
  // The world-space ray through pixel coordinates (u, v): origin and unit direction.
  void ray(double u, double v, Eigen::Vector3d& origin, Eigen::Vector3d& direction) const;
  // Throws std::invalid_argument naming the camera and the bad field (size, focal, R not a rotation,
  // near <= 0 for perspective, non-finite values).
  void validate() const;
};

// A camera at `eye` looking at `target` with `up` as the world's up (OpenCV axes, see above).
Eigen::Matrix3d look_at_rotation(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                                 const Eigen::Vector3d& up);

// Intrinsics from a vertical field of view: fx = fy = (height/2) / tan(fov_y/2), principal point at
// the image centre ((width-1)/2, (height-1)/2).
Camera perspective_camera(int width, int height, double fov_y_degrees, const Eigen::Vector3d& eye,
                          const Eigen::Vector3d& target,
                          const Eigen::Vector3d& up = Eigen::Vector3d::UnitY());

// An orthographic camera at `eye` looking at `target`; the image spans ±half_width metres horizontally
// around the target (vertically ±half_width·height/width).
Camera orthographic_camera(int width, int height, double half_width, const Eigen::Vector3d& eye,
                           const Eigen::Vector3d& target,
                           const Eigen::Vector3d& up = Eigen::Vector3d::UnitY());

// The reference's texture views, in its order: front (+Z), back (-Z), left (+X), right (-X),
// orthographic, square `resolution`², window ±half_window m about `centre`, the camera `distance` m
// from the centre (depth only matters for ordering and the near plane).
std::vector<Camera> reference_views(const Eigen::Vector3d& centre, int resolution, double half_window = 1.0,
                                    double distance = 10.0);

struct TurntableOptions {
  int views = 8;
  int width = 512, height = 512;
  Projection projection = Projection::Perspective;
  double distance = 3.0;           // metres from the centre
  double fov_y_degrees = 40.0;     // perspective
  double half_window = 1.0;        // orthographic
  double elevation_degrees = 0.0;  // above the horizontal plane
};
// N views about the vertical axis through `centre`; view k at azimuth 360°·k/N from the front (+Z)
// towards the subject's left (+X), so N = 4 gives front, left, back, right.
std::vector<Camera> turntable(const Eigen::Vector3d& centre, const TurntableOptions& options);

// JSON for the CLI, the stages' requests and the reports:
//   {"name": "front", "projection": "orthographic" | "perspective", "width": 800, "height": 800,
//    "fx": .., "fy": .., "cx": .., "cy": .., "R": [9 numbers, row-major], "t": [3], "near": ..}
nlohmann::json camera_to_json(const Camera& camera);
// Throws std::invalid_argument "WHERE: FIELD: problem" for a missing or wrong field, then validates.
Camera camera_from_json(const nlohmann::json& j, const std::string& where);

}  // namespace ctrlavatar::render
