#include "geometry/body/bvh.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

namespace {

// Whitespace tokens with their line numbers, for error messages.
class Tokens {
 public:
  Tokens(std::istream& in, const std::string& file) : file_(file) {
    std::string line;
    size_t n = 0;
    while (std::getline(in, line)) {
      ++n;
      std::istringstream ls(line);
      std::string t;
      while (ls >> t) toks_.emplace_back(t, n);
      if (!toks_.empty() && toks_.back().first == "MOTION") break;  // frames are read line by line
    }
  }
  bool done() const { return pos_ >= toks_.size(); }
  const std::string& peek() const { return done() ? empty_ : toks_[pos_].first; }
  size_t line() const { return done() ? (toks_.empty() ? 0 : toks_.back().second) : toks_[pos_].second; }
  std::string next(const std::string& what) {
    if (done())
      throw LoadError(file_, "line " + std::to_string(line()), "unexpected end of file, expected " + what);
    return toks_[pos_++].first;
  }
  void expect(const std::string& word) {
    const size_t l = line();
    const std::string t = next("'" + word + "'");
    if (t != word)
      throw LoadError(file_, "line " + std::to_string(l), "expected '" + word + "', found '" + t + "'");
  }
  double number(const std::string& what) {
    const size_t l = line();
    const std::string t = next(what);
    char* end = nullptr;
    const double v = std::strtod(t.c_str(), &end);
    if (end == t.c_str() || *end != '\0' || !std::isfinite(v))
      throw LoadError(file_, "line " + std::to_string(l), what + ": '" + t + "' is not a finite number");
    return v;
  }

 private:
  std::vector<std::pair<std::string, size_t>> toks_;
  size_t pos_ = 0;
  const std::string& file_;
  const std::string empty_;
};

BvhChannel parse_channel(const std::string& s, const std::string& file, size_t line,
                         const std::string& joint) {
  static const std::pair<const char*, BvhChannel> names[] = {
      {"Xposition", BvhChannel::Xposition}, {"Yposition", BvhChannel::Yposition},
      {"Zposition", BvhChannel::Zposition}, {"Xrotation", BvhChannel::Xrotation},
      {"Yrotation", BvhChannel::Yrotation}, {"Zrotation", BvhChannel::Zrotation}};
  for (const auto& [n, c] : names)
    if (s == n) return c;
  throw LoadError(file, "joint " + joint + " (line " + std::to_string(line) + ")",
                  "unknown channel '" + s + "'");
}

// One joint's header: "{", OFFSET and (for a joint) CHANNELS; appends the joint and returns its
// index. Its children and the closing "}" are read by parse_hierarchy.
int parse_joint_header(Tokens& t, BvhMotion& m, int parent, const std::string& name, bool end_site,
                       const std::string& file) {
  BvhJoint j;
  j.name = end_site ? m.joints[static_cast<size_t>(parent)].name + "/end" : name;
  j.parent = parent;
  j.end_site = end_site;
  t.expect("{");
  t.expect("OFFSET");
  for (int a = 0; a < 3; ++a) j.offset[a] = t.number("OFFSET of " + j.name);
  if (!end_site && t.peek() == "CHANNELS") {
    t.next("CHANNELS");
    const size_t l = t.line();
    const double n = t.number("channel count of " + j.name);
    if (n < 0 || n > 6 || n != std::floor(n))
      throw LoadError(file, "joint " + j.name + " (line " + std::to_string(l) + ")",
                      "channel count must be 0–6");
    for (int c = 0; c < static_cast<int>(n); ++c) {
      const size_t cl = t.line();
      const std::string s = t.next("a channel name of " + j.name);
      if (cl != l)
        throw LoadError(file, "joint " + j.name + " (line " + std::to_string(l) + ")",
                        "CHANNELS " + std::to_string(static_cast<int>(n)) + " lists only " +
                            std::to_string(c) + " channels (a channel is missing)");
      j.channels.push_back(parse_channel(s, file, cl, j.name));
    }
    if (!t.done() && t.line() == l)
      throw LoadError(file, "joint " + j.name + " (line " + std::to_string(l) + ")",
                      "more channel names than the count " + std::to_string(static_cast<int>(n)));
  }
  j.first_channel = m.channel_count;
  m.channel_count += j.channels.size();
  m.joints.push_back(j);
  return static_cast<int>(m.joints.size()) - 1;
}

// The hierarchy below ROOT, without recursion: `open` holds the joints whose "}" is still to come,
// so a hostile nesting costs heap, not stack, and stops at kMaxBvhDepth.
void parse_hierarchy(Tokens& t, BvhMotion& m, const std::string& root_name, const std::string& file) {
  std::vector<int> open{parse_joint_header(t, m, -1, root_name, false, file)};
  while (!open.empty()) {
    const int self = open.back();
    const std::string k = t.next("JOINT, End Site or '}'");
    if (k == "}") {
      open.pop_back();
      continue;
    }
    if (m.joints[static_cast<size_t>(self)].end_site)
      throw LoadError(file, "line " + std::to_string(t.line()), "an End Site has no children");
    if (k != "JOINT" && k != "End")
      throw LoadError(file, "joint " + m.joints[static_cast<size_t>(self)].name, "unexpected '" + k + "'");
    if (open.size() >= kMaxBvhDepth)
      throw LoadError(
          file,
          "joint " + m.joints[static_cast<size_t>(self)].name + " (line " + std::to_string(t.line()) + ")",
          "the hierarchy nests deeper than " + std::to_string(kMaxBvhDepth) + " joints");
    if (k == "JOINT") {
      open.push_back(parse_joint_header(t, m, self, t.next("joint name"), false, file));
    } else {
      t.expect("Site");
      open.push_back(parse_joint_header(t, m, self, "", true, file));
    }
  }
}

Eigen::Matrix3d axis_rotation(int axis, double degrees) {
  return Eigen::AngleAxisd(degrees * (3.14159265358979323846 / 180.0), Eigen::Vector3d::Unit(axis))
      .toRotationMatrix();
}

}  // namespace

int BvhMotion::find_joint(const std::string& name) const {
  for (size_t j = 0; j < joints.size(); ++j)
    if (joints[j].name == name) return static_cast<int>(j);
  return -1;
}

Matrices4 BvhMotion::local_matrices(size_t frame) const {
  Matrices4 out(joints.size());
  const double* v = values.data() + frame * channel_count;
  for (size_t j = 0; j < joints.size(); ++j) {
    const BvhJoint& jt = joints[j];
    Eigen::Vector3d t = jt.offset;
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    for (size_t c = 0; c < jt.channels.size(); ++c) {
      const double x = v[jt.first_channel + c];
      switch (jt.channels[c]) {
        case BvhChannel::Xposition:
          t.x() += x;
          break;
        case BvhChannel::Yposition:
          t.y() += x;
          break;
        case BvhChannel::Zposition:
          t.z() += x;
          break;
        case BvhChannel::Xrotation:
          r = r * axis_rotation(0, x);
          break;
        case BvhChannel::Yrotation:
          r = r * axis_rotation(1, x);
          break;
        case BvhChannel::Zrotation:
          r = r * axis_rotation(2, x);
          break;
      }
    }
    out[j].setIdentity();
    out[j].topLeftCorner<3, 3>() = r;
    out[j].topRightCorner<3, 1>() = t;
  }
  return out;
}

Matrices4 BvhMotion::world_matrices(size_t frame) const {
  Matrices4 w = local_matrices(frame);
  for (size_t j = 0; j < joints.size(); ++j)
    if (joints[j].parent >= 0) w[j] = w[static_cast<size_t>(joints[j].parent)] * w[j];
  return w;
}

BvhMotion read_bvh(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::ifstream in(path);
  if (!in) throw LoadError(file, "", "cannot open file");
  BvhMotion m;
  m.source = file;
  Tokens t(in, file);
  t.expect("HIERARCHY");
  t.expect("ROOT");
  parse_hierarchy(t, m, t.next("root name"), file);
  if (t.peek() == "ROOT")
    throw LoadError(file, "line " + std::to_string(t.line()), "several ROOT hierarchies are not supported");
  t.expect("MOTION");

  // The frame section, line by line: "Frames: N", "Frame Time: dt", then N lines of values.
  std::string line;
  size_t line_no = 0;
  auto next_line = [&](const char* what) {
    while (std::getline(in, line)) {
      ++line_no;
      if (line.find_first_not_of(" \t\r") != std::string::npos) return;
    }
    throw LoadError(file, what, "unexpected end of file");
  };
  next_line("Frames");
  {
    std::istringstream ls(line);
    std::string key;
    double n = -1;
    ls >> key >> n;
    if (key != "Frames:" || n < 0 || n != std::floor(n) || n > 1e9)
      throw LoadError(file, "Frames", "expected 'Frames: <count>', found '" + line + "'");
    m.frame_count = static_cast<size_t>(n);
  }
  next_line("Frame Time");
  {
    std::istringstream ls(line);
    std::string a, b;
    double dt = 0;
    ls >> a >> b >> dt;
    if (a != "Frame" || b != "Time:" || !(dt > 0))
      throw LoadError(file, "Frame Time",
                      "expected 'Frame Time: <seconds>' with a positive time, found '" + line + "'");
    m.frame_time = dt;
  }
  // Reserve what a sane file needs; a corrupt frame count fails on the missing lines instead.
  m.values.reserve(std::min<size_t>(m.frame_count, size_t(1) << 20) * m.channel_count);
  for (size_t f = 0; f < m.frame_count; ++f) {
    const std::string field = "frame " + std::to_string(f);
    if (!std::getline(in, line))
      throw LoadError(file, field,
                      "the file ends after " + std::to_string(f) + " of " + std::to_string(m.frame_count) +
                          " frames (truncated)");
    const char* p = line.c_str();
    size_t count = 0;
    while (true) {
      char* end = nullptr;
      while (*p == ' ' || *p == '\t' || *p == '\r') ++p;
      if (*p == '\0') break;
      const double v = std::strtod(p, &end);
      if (end == p || !std::isfinite(v) || (*end != '\0' && *end != ' ' && *end != '\t' && *end != '\r'))
        throw LoadError(file, field,
                        "value " + std::to_string(count) + " is not a finite number (line " +
                            std::to_string(line_no + f + 1) + ")");
      if (count < m.channel_count) m.values.push_back(v);
      ++count;
      p = end;
    }
    if (count != m.channel_count)
      throw LoadError(file, field,
                      std::to_string(count) + " values, the hierarchy declares " +
                          std::to_string(m.channel_count) + " channels (a missing or extra channel?)");
  }
  return m;
}

}  // namespace ctrlavatar::geometry
