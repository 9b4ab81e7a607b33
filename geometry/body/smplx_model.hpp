#pragma once
// SMPL-X v1.1 body models from their .npz files (male, female or neutral), keys as in
// ../shared/spec/REFERENCE.md: v_template, f, shapedirs (300 shape + 100 expression directions,
// or fewer), posedirs, J_regressor, kintree_table, weights, hands_components{l,r}, hands_mean{l,r}.
// Everything else (landmarks, pickled joint2num/part2num) is skipped without being decoded.
#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"

namespace ctrlavatar::geometry {

// The 55 SMPL-X joint names in index order (0 pelvis … 21 right_wrist, 22 jaw, 23/24 eyes, 25–39
// left hand, 40–54 right hand).
const std::vector<std::string>& smplx_joint_names();
constexpr int kSmplxJointCount = 55;

// One hand's pose space: full 45-value axis-angle = mean + coefficients · components(first n rows).
struct HandPca {
  Eigen::MatrixXd components;  // rows are components, 45 columns
  Eigen::VectorXd mean;        // 45, the hand pose at zero coefficients (unless flat_hand_mean)
  bool empty() const { return components.size() == 0; }
};

struct SmplxModel {
  BodyModel body;  // at mean shape and neutral expression, joints from the regressor
  HandPca left_hand, right_hand;
};

struct SmplxLoadOptions {
  int shape_count = 10;       // betas kept (fewer if the file has fewer)
  int expression_count = 10;  // expression coefficients kept
};

// Throws LoadError naming the file and key for a missing key, a wrong shape or dtype, non-finite
// values, an out-of-range parent or face index, or skinning weights that do not sum to 1.
SmplxModel load_smplx(const std::filesystem::path& npz, const SmplxLoadOptions& options = {});

}  // namespace ctrlavatar::geometry
