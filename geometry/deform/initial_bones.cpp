#include "geometry/deform/initial_bones.hpp"

#include <algorithm>

#include "geometry/mesh/nearest_point.hpp"

namespace ctrlavatar::geometry {

const std::vector<int>& smplx_initial_bones(BodyPart part) {
  static const std::vector<int> body = {0, 1, 2, 4, 5, 16, 17, 18, 19};
  static const std::vector<int> face = {12, 15, 22};
  static const std::vector<int> left_hand = {20, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39};
  static const std::vector<int> right_hand = {21, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54};
  switch (part) {
    case BodyPart::Face:
      return face;
    case BodyPart::LeftHand:
      return left_hand;
    case BodyPart::RightHand:
      return right_hand;
    case BodyPart::Body:
      break;
  }
  return body;
}

std::vector<int> initial_bones_from_nearest_vertex(ocl::Context& ctx, const BodyModel& model,
                                                   const std::vector<float>& posed_vertices,
                                                   const std::vector<float>& x_d, size_t slots,
                                                   size_t top_weights) {
  const size_t n = x_d.size() / 3, J = model.joint_count();
  const auto nearest = nearest_points(ctx, x_d, posed_vertices);
  std::vector<std::vector<int>> children(J);
  for (size_t j = 0; j < J; ++j)
    if (model.joints[j].parent >= 0) children[size_t(model.joints[j].parent)].push_back(int(j));
  std::vector<int> out(n * slots, -1);
  std::vector<std::pair<double, int>> order;
  for (size_t i = 0; i < n; ++i) {
    const size_t v = size_t(nearest.index[i]);
    order.clear();
    for (uint32_t e = model.weights.offsets[v]; e < model.weights.offsets[v + 1]; ++e)
      if (model.weights.weights[e] > 0)
        order.emplace_back(-model.weights.weights[e], model.weights.joints[e]);
    std::sort(order.begin(), order.end());
    size_t used = 0;
    auto add = [&](int b) {
      if (b < 0 || used >= slots) return;
      for (size_t a = 0; a < used; ++a)
        if (out[i * slots + a] == b) return;
      out[i * slots + used++] = b;
    };
    const size_t top = std::min(top_weights, order.size());
    for (size_t a = 0; a < top; ++a) add(order[a].second);
    for (size_t a = 0; a < top; ++a) add(model.joints[size_t(order[a].second)].parent);
    for (size_t a = 0; a < top; ++a)
      for (int c : children[size_t(order[a].second)]) add(c);
  }
  return out;
}

}  // namespace ctrlavatar::geometry
