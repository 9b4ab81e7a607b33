#include "geometry/body/part_labels.hpp"

#include <algorithm>
#include <array>
#include <optional>
#include <cctype>
#include <string>

namespace ctrlavatar::geometry {

namespace {

std::string squash(const std::string& s) {  // lower case, letters and digits only
  std::string out;
  for (char c : s)
    if (std::isalnum(static_cast<unsigned char>(c)))
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool ends_with_one_of(const std::string& name, std::initializer_list<const char*> suffixes) {
  return std::any_of(suffixes.begin(), suffixes.end(), [&](const char* x) {
    const std::string sfx = x;
    return name.size() >= sfx.size() && name.compare(name.size() - sfx.size(), sfx.size(), sfx) == 0;
  });
}

// The part a joint starts, if its (squashed) name ends like a wrist or a head in the common rig
// conventions: SMPL-X "left_wrist", Unreal/MPFB "hand_l", Mixamo "mixamorig:LeftHand", 3ds Max
// "Bip01 L Hand", Blender "hand.L".
std::optional<BodyPart> part_root(const std::string& raw) {
  const std::string n = squash(raw);
  if (ends_with_one_of(n, {"leftwrist", "lwrist", "wristl", "handl", "lefthand", "lhand"}))
    return BodyPart::LeftHand;
  if (ends_with_one_of(n, {"rightwrist", "rwrist", "wristr", "handr", "righthand", "rhand"}))
    return BodyPart::RightHand;
  if (ends_with_one_of(n, {"head"}) && !ends_with_one_of(n, {"forehead"})) return BodyPart::Face;
  return std::nullopt;
}

}  // namespace

std::vector<BodyPart> joint_parts(const BodyModel& model) {
  const size_t n = model.joints.size();
  std::vector<BodyPart> parts(n, BodyPart::Body);
  // A joint inherits the nearest part root on its path to the skeleton root.
  for (size_t j = 0; j < n; ++j) {
    size_t steps = 0;
    for (int k = static_cast<int>(j); k >= 0 && steps <= n;
         k = model.joints[static_cast<size_t>(k)].parent, ++steps) {
      if (auto p = part_root(model.joints[static_cast<size_t>(k)].name)) {
        parts[j] = *p;
        break;
      }
    }
  }
  return parts;
}

std::vector<BodyPart> part_labels_from_weights(const BodyModel& model) {
  const std::vector<BodyPart> parts = joint_parts(model);
  const auto& w = model.weights;
  std::vector<BodyPart> labels(w.vertex_count(), BodyPart::Body);
  for (size_t v = 0; v < w.vertex_count(); ++v) {
    std::array<double, 4> mass{};
    for (uint32_t k = w.offsets[v]; k < w.offsets[v + 1]; ++k) {
      const int j = w.joints[k];
      if (j >= 0 && static_cast<size_t>(j) < parts.size())
        mass[static_cast<size_t>(parts[static_cast<size_t>(j)])] += w.weights[k];
    }
    labels[v] = static_cast<BodyPart>(std::max_element(mass.begin(), mass.end()) - mass.begin());
  }
  return labels;
}

}  // namespace ctrlavatar::geometry
