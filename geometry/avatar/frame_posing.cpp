#include "geometry/avatar/frame_posing.hpp"

#include <algorithm>
#include <cmath>

#include "nn/tensor.hpp"

namespace ctrlavatar::geometry {

std::vector<float> frame_condition(const SmplxPose& pose) {
  std::vector<float> body_pose(kBodyPoseWidth), expression(kExpressionWidth, 0.0f);
  for (int j = 0; j < 21; ++j)
    for (int a = 0; a < 3; ++a) body_pose[size_t(3 * j + a)] = float(pose.body(j, a));
  for (Eigen::Index e = 0; e < pose.expression.size() && size_t(e) < kExpressionWidth; ++e)
    expression[size_t(e)] = float(pose.expression(e));
  return pose_condition(body_pose, expression);
}

double body_pose_distance(const SmplxPose& a, const SmplxPose& b) { return (a.body - b.body).norm(); }

std::vector<float> pose_canonical_mesh(ocl::Context& ctx, AvatarModel& model, AvatarPoser& poser,
                                       const CanonicalBody& body,
                                       const std::vector<float>& canonical_vertices, const SmplxPose& pose,
                                       bool lbs_only, PosingReport* report) {
  const std::vector<float> bones = body.relative_bones(pose);
  if (!lbs_only) {
    PosedAvatar posed = poser.pose(ctx, model, canonical_vertices, frame_condition(pose), bones);
    if (report) *report = posed.report;
    return std::move(posed.posed);
  }
  // LBS of x_o itself: the skinning weights at the canonical mesh's vertices, no delta.
  const size_t V = canonical_vertices.size() / 3, J = model.skinning().joints();
  const size_t chunk = std::max<size_t>(1, poser.chunk_points(ctx, model));
  auto& q = ctx.queue();
  LinearBlendSkinning lbs(ctx);
  ocl::Buffer<float> bones_d(ctx, bones, "lbs-only bones");
  std::vector<float> out(3 * V);
  ocl::Buffer<float> posed_d;
  for (size_t begin = 0; begin < V; begin += chunk) {
    const size_t P = std::min(chunk, V - begin);
    std::vector<float> x(canonical_vertices.begin() + std::ptrdiff_t(3 * begin),
                         canonical_vertices.begin() + std::ptrdiff_t(3 * (begin + P)));
    nn::Tensor x_t(ctx, x, P, 3, 1, "lbs-only x_o");
    const nn::Tensor& w = model.skinning().weights(ctx, x_t);
    if (posed_d.size() < 3 * P) posed_d = ocl::Buffer<float>(ctx, 3 * P, "lbs-only posed");
    lbs.forward(x_t.buffer(), w.buffer(), bones_d, P, J, posed_d);
    posed_d.download(q, out.data() + 3 * begin, 3 * P);
  }
  q.finish();
  if (report) {
    *report = PosingReport{};
    report->vertices = V;
  }
  return out;
}

}  // namespace ctrlavatar::geometry
