#include "motion/skeleton_mapping.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>

#include "core/error.h"
#include "motion/bvh.h"

namespace waymark {
namespace fs = std::filesystem;

namespace {

// ---- Names -------------------------------------------------------------------------------

// Lower case, alphanumerics only, namespaces ("mixamorig:") stripped.
std::string normalized(std::string n) {
  const auto colon = n.rfind(':');
  if (colon != std::string::npos) n = n.substr(colon + 1);
  std::string l;
  for (char c : n)
    if (std::isalnum(static_cast<unsigned char>(c))) l += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return l;
}

// Words of a name: split at separators, case changes and digits ("Bip01 L Thigh" → bip, 01, l,
// thigh; "LHipJoint" → l, hip, joint; "upper_arm.L.001" → upper, arm, l, 001).
std::vector<std::string> words(const std::string& name) {
  std::string n = name;
  const auto colon = n.rfind(':');
  if (colon != std::string::npos) n = n.substr(colon + 1);
  std::vector<std::string> out;
  std::string cur;
  auto flush = [&] {
    if (!cur.empty()) out.push_back(cur);
    cur.clear();
  };
  for (std::size_t i = 0; i < n.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(n[i]);
    if (!std::isalnum(c)) {
      flush();
      continue;
    }
    if (!cur.empty()) {
      const unsigned char p = static_cast<unsigned char>(n[i - 1]);
      const bool digit_change = std::isdigit(c) != std::isdigit(p);
      const bool lower_to_upper = std::islower(p) && std::isupper(c);
      // "LHip": an upper-case letter followed by upper then lower starts a new word.
      const bool acronym_end = std::isupper(p) && std::isupper(c) && i + 1 < n.size() &&
                               std::islower(static_cast<unsigned char>(n[i + 1]));
      if (digit_change || lower_to_upper || acronym_end) flush();
    }
    cur += static_cast<char>(std::tolower(c));
  }
  flush();
  return out;
}

bool has_word(const std::vector<std::string>& w, std::initializer_list<const char*> any) {
  for (const auto& x : w)
    for (const char* a : any)
      if (x == a) return true;
  return false;
}

// +1 left, -1 right, 0 the name does not say.
int side_of_name(const std::string& name) {
  const auto w = words(name);
  const bool l = has_word(w, {"l", "left", "lft"}), r = has_word(w, {"r", "right", "rt", "rgt"});
  return l == r ? 0 : (l ? 1 : -1);
}

bool end_like(const std::string& name) {
  return has_word(words(name), {"end", "nub", "tip", "top", "site", "effector"});
}

// "thigh.L.001" continues "thigh.L" (Blender's split bones): the name without its trailing
// digits is its parent's.
bool continues_parent(const BvhFile& f, int j) {
  const int p = f.joints[static_cast<std::size_t>(j)].parent;
  if (p < 0) return false;
  auto stem = [](const std::string& s) {
    std::string n = normalized(s);
    if (n.empty() || !std::isdigit(static_cast<unsigned char>(n.back()))) return std::string();
    while (!n.empty() && std::isdigit(static_cast<unsigned char>(n.back()))) n.pop_back();
    return n;
  };
  const std::string a = stem(f.joints[static_cast<std::size_t>(j)].name);
  return !a.empty() && a == normalized(f.joints[static_cast<std::size_t>(p)].name);
}

// ---- Name tables (known namings, taken as they are) --------------------------------------

struct Naming {
  const char* name;
  std::array<std::vector<const char*>, kJoints> candidates;  // normalized names per joint
};

const std::vector<Naming>& namings() {
  static const std::vector<Naming> tables = {
      {"smplx",
       {{{"pelvis"}, {"lefthip"}, {"righthip"}, {"spine1"}, {"leftknee"}, {"rightknee"}, {"spine2"},
         {"leftankle"}, {"rightankle"}, {"spine3"}, {"leftfoot"}, {"rightfoot"}, {"neck"}, {"leftcollar"},
         {"rightcollar"}, {"head"}, {"leftshoulder"}, {"rightshoulder"}, {"leftelbow"}, {"rightelbow"},
         {"leftwrist"}, {"rightwrist"}}}},
      // CMU (the cgspeed BVH conversion): Hips, LowerBack, Spine, Spine1, Neck, Neck1, Head,
      // LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase.
      {"cmu",
       {{{"hips"}, {"leftupleg"}, {"rightupleg"}, {"lowerback"}, {"leftleg"}, {"rightleg"}, {"spine"},
         {"leftfoot"}, {"rightfoot"}, {"spine1"}, {"lefttoebase"}, {"righttoebase"}, {"neck"},
         {"leftshoulder"}, {"rightshoulder"}, {"head"}, {"leftarm"}, {"rightarm"}, {"leftforearm"},
         {"rightforearm"}, {"lefthand"}, {"righthand"}}}},
      // LaFAN1 / Mixamo: Hips, Spine, Spine1, Spine2, Neck, Head, LeftShoulder, LeftArm,
      // LeftForeArm, LeftHand, LeftUpLeg, LeftLeg, LeftFoot, LeftToe(Base).
      {"lafan",
       {{{"hips"}, {"leftupleg"}, {"rightupleg"}, {"spine"}, {"leftleg"}, {"rightleg"}, {"spine1"},
         {"leftfoot"}, {"rightfoot"}, {"spine2"}, {"lefttoe", "lefttoebase"}, {"righttoe", "righttoebase"},
         {"neck"}, {"leftshoulder"}, {"rightshoulder"}, {"head"}, {"leftarm"}, {"rightarm"},
         {"leftforearm"}, {"rightforearm"}, {"lefthand"}, {"righthand"}}}},
  };
  return tables;
}

// ---- The hierarchy as a tree with its rest pose -------------------------------------------

struct Tree {
  const BvhFile& f;
  std::vector<std::vector<int>> children;
  std::vector<Eigen::Vector3d> rest;  // rest global positions, file units and axes
  std::vector<int> size, depth, level;
  std::vector<Eigen::Vector3d> centroid;  // mean rest position of the subtree

  explicit Tree(const BvhFile& file) : f(file) {
    const std::size_t n = f.joints.size();
    children.resize(n);
    rest.resize(n);
    level.assign(n, 0);
    for (std::size_t j = 0; j < n; ++j) {
      const int p = f.joints[j].parent;
      if (p < 0) {
        rest[j] = f.joints[j].offset;
      } else {
        children[static_cast<std::size_t>(p)].push_back(static_cast<int>(j));
        rest[j] = rest[static_cast<std::size_t>(p)] + f.joints[j].offset;
        level[j] = level[static_cast<std::size_t>(p)] + 1;
      }
    }
    size.assign(n, 1);
    depth.assign(n, 1);
    std::vector<Eigen::Vector3d> sum = rest;  // of the subtree's rest positions
    for (std::size_t k = n; k-- > 0;) {  // children come after their parents
      for (int c : children[k]) {
        const auto cu = static_cast<std::size_t>(c);
        sum[k] += sum[cu];
        size[k] += size[cu];
        depth[k] = std::max(depth[k], depth[cu] + 1);
      }
    }
    centroid.resize(n);
    for (std::size_t k = 0; k < n; ++k) centroid[k] = sum[k] / size[k];
  }
  const std::string& name(int j) const { return f.joints[static_cast<std::size_t>(j)].name; }
  int parent(int j) const { return f.joints[static_cast<std::size_t>(j)].parent; }
  const Eigen::Vector3d& at(int j) const { return rest[static_cast<std::size_t>(j)]; }
  // From j down the deepest child (ties: the larger subtree, then the first).
  std::vector<int> main_path(int j) const {
    std::vector<int> p{j};
    for (;;) {
      const auto& ch = children[static_cast<std::size_t>(p.back())];
      if (ch.empty()) break;
      int best = ch.front();
      for (int c : ch) {
        const auto cu = static_cast<std::size_t>(c), bu = static_cast<std::size_t>(best);
        if (depth[cu] > depth[bu] || (depth[cu] == depth[bu] && size[cu] > size[bu])) best = c;
      }
      p.push_back(best);
    }
    return p;
  }
  // The joints from `from` (exclusive) down to `to` (inclusive).
  std::vector<int> between(int from, int to) const {
    std::vector<int> p;
    for (int j = to; j >= 0 && j != from; j = parent(j)) p.push_back(j);
    std::reverse(p.begin(), p.end());
    return p;
  }
};

// The signed unit axis nearest to v, leaving out axis `skip` (-1: none).
Eigen::Vector3d snap(const Eigen::Vector3d& v, int skip = -1) {
  int a = -1;
  for (int i = 0; i < 3; ++i)
    if (i != skip && (a < 0 || std::abs(v[i]) > std::abs(v[a]))) a = i;
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  out[a] = v[a] < 0 ? -1.0 : 1.0;
  return out;
}
int axis_of(const Eigen::Vector3d& unit) {
  for (int i = 0; i < 3; ++i)
    if (unit[i] != 0) return i;
  return 1;
}
Eigen::Vector3d horizontal(const Eigen::Vector3d& v, const Eigen::Vector3d& up) { return v - up * v.dot(up); }

std::string side_word(int side) { return side > 0 ? "left" : "right"; }

// ---- Structure ----------------------------------------------------------------------------

struct Found {
  SkeletonMapping m;
  Eigen::Vector3d up, forward, left;
};

void set_virtual(SkeletonMapping& m, int k, int bone_end, double fraction) {
  m.joint[static_cast<std::size_t>(k)] = -1;
  m.bone_end[static_cast<std::size_t>(k)] = bone_end;
  m.fraction[static_cast<std::size_t>(k)] = fraction;
}

struct Leg {
  int hip = -1, knee = -1, ankle = -1, foot = -1, branch = -1;
};

// The middle joint of a limb (knee, elbow): among the candidates after index `from` on the
// path, the one farthest from both path[from] and `end` (split joints near either end lose);
// 0 when there is none.
std::size_t middle_joint(const Tree& t, const std::vector<int>& path, const std::vector<std::size_t>& cand,
                         std::size_t from, int end) {
  double best = -1;
  std::size_t m = 0;
  for (std::size_t i : cand) {
    if (i <= from) continue;
    const double d = std::min((t.at(path[i]) - t.at(path[from])).norm(), (t.at(path[i]) - t.at(end)).norm());
    if (d > best) {
      best = d;
      m = i;
    }
  }
  return m;
}

Leg find_leg(const Tree& t, int pelvis, int branch, const Eigen::Vector3d& up, const std::string& source) {
  Leg leg;
  leg.branch = branch;
  std::vector<int> path = t.main_path(branch);
  const std::string from = " (the chain from \"" + t.name(branch) + "\")";
  auto h = [&](int j) { return (t.at(j) - t.at(pelvis)).dot(up); };
  double lowest = h(path.front());
  for (int j : path) lowest = std::min(lowest, h(j));
  const double drop = h(path.front()) - lowest;
  if (drop <= 0) throw Error(source + ": a leg" + from + " does not go down from the pelvis");
  // The ankle: where the chain turns forward to the toes, in the lower half of the leg.
  std::size_t a = 0;
  for (std::size_t i = 1; i + 1 < path.size() && a == 0; ++i) {
    const Eigen::Vector3d seg = t.at(path[i + 1]) - t.at(path[i]);
    if (horizontal(seg, up).norm() > std::abs(seg.dot(up)) && h(path[i]) < h(path.front()) - 0.5 * drop) a = i;
  }
  if (a == 0)
    throw Error(source + ": cannot find the ankle of a leg" + from +
                ": the chain never turns forward to a toe joint (a foot joint below the ankle is needed)");
  leg.ankle = path[a];
  leg.foot = path[a + 1];
  // Candidates for hip and knee: not split continuations of their parent's bone.
  std::vector<std::size_t> cand;
  for (std::size_t i = 0; i < a; ++i)
    if (i == 0 || !continues_parent(t.f, path[i])) cand.push_back(i);
  // The hip: where the chain has left the pelvis sideways.
  double widest = 0;
  for (std::size_t i : cand) widest = std::max(widest, horizontal(t.at(path[i]) - t.at(pelvis), up).norm());
  std::size_t hi = cand.front();
  for (std::size_t i : cand)
    if (widest > 1e-9 && horizontal(t.at(path[i]) - t.at(pelvis), up).norm() >= 0.5 * widest) {
      hi = i;
      break;
    }
  // The knee: the joint between hip and ankle farthest from both.
  std::size_t ki = middle_joint(t, path, cand, hi, leg.ankle);
  if (ki == 0 && hi > cand.front()) {
    // The widest joint came too late to leave room for a knee: the hip is the chain's first.
    hi = cand.front();
    ki = middle_joint(t, path, cand, hi, leg.ankle);
  }
  if (ki == 0)
    throw Error(source + ": a leg" + from + " has no knee between its hip \"" + t.name(path[hi]) +
                "\" and its ankle \"" + t.name(leg.ankle) + "\"");
  leg.hip = path[hi];
  leg.knee = path[ki];
  return leg;
}

struct Arm {
  int collar = -1, shoulder = -1, elbow = -1, wrist = -1, branch = -1;
};

Arm find_arm(const Tree& t, int branch, const std::string& source, const std::string& side) {
  Arm arm;
  arm.branch = branch;
  std::vector<int> path = t.main_path(branch);
  while (path.size() > 1 && t.children[static_cast<std::size_t>(path.back())].empty() && end_like(t.name(path.back())))
    path.pop_back();
  const std::string from = " (the " + side + " arm, from \"" + t.name(branch) + "\")";
  // The wrist: where the fingers branch (two or more chains of two joints or more)...
  std::size_t w = 0;
  for (std::size_t i = 2; i < path.size() && w == 0; ++i) {
    int deep = 0;
    for (int c : t.children[static_cast<std::size_t>(path[i])]) deep += t.depth[static_cast<std::size_t>(c)] >= 2;
    if (deep >= 2) w = i;
  }
  // ... else the end of the arm's last long bone (hand and finger bones are short).
  if (w == 0) {
    double longest = 0;
    for (std::size_t i = 2; i < path.size(); ++i) longest = std::max(longest, (t.at(path[i]) - t.at(path[i - 1])).norm());
    for (std::size_t i = 2; i < path.size(); ++i)
      if ((t.at(path[i]) - t.at(path[i - 1])).norm() >= 0.5 * longest) w = i;
  }
  if (w < 2) throw Error(source + ": cannot find the wrist" + from + ": the chain has fewer than three joints");
  arm.wrist = path[w];
  std::vector<std::size_t> cand;
  for (std::size_t i = 0; i < w; ++i)
    if (i == 0 || !continues_parent(t.f, path[i])) cand.push_back(i);
  // The elbow: between the arm's start and the wrist, farthest from both.
  const std::size_t e = middle_joint(t, path, cand, 0, arm.wrist);
  if (e == 0) throw Error(source + ": no elbow" + from + " between \"" + t.name(path[0]) + "\" and the wrist");
  arm.elbow = path[e];
  // The shoulder: the upper arm is about 1.1 forearms long; the collar is the joint before.
  const double forearm = (t.at(arm.wrist) - t.at(arm.elbow)).norm();
  std::size_t s = cand.front();
  double off = 1e300;
  for (std::size_t i : cand) {
    if (i >= e) break;
    const double d = std::abs((t.at(arm.elbow) - t.at(path[i])).norm() - 1.1 * forearm);
    if (d < off) {
      off = d;
      s = i;
    }
  }
  arm.shoulder = path[s];
  arm.collar = s > 0 ? path[0] : -1;
  return arm;
}

Found map_by_structure(const BvhFile& f, const std::string& source) {
  const Tree t(f);
  const int n = static_cast<int>(f.joints.size());
  Found out;
  SkeletonMapping& m = out.m;
  m.joint.fill(-1);
  m.bone_end.fill(-1);
  m.fraction.fill(0.0);
  m.method = "structure";
  // 1. The pelvis: nearest the root with three chains of 4+ joints below it.
  constexpr int kDeep = 4;
  int pelvis = -1;
  for (int j = 0; j < n; ++j) {
    int deep = 0;
    for (int c : t.children[static_cast<std::size_t>(j)]) deep += t.depth[static_cast<std::size_t>(c)] >= kDeep;
    if (deep >= 3 && (pelvis < 0 || t.level[static_cast<std::size_t>(j)] < t.level[static_cast<std::size_t>(pelvis)])) pelvis = j;
  }
  if (pelvis < 0)
    throw Error(source + ": no pelvis found: no joint has three chains of " + std::to_string(kDeep) +
                "+ joints below it (a spine and two legs)");
  std::vector<int> branches;
  for (int c : t.children[static_cast<std::size_t>(pelvis)])
    if (t.depth[static_cast<std::size_t>(c)] >= kDeep) branches.push_back(c);
  const int spine = *std::max_element(branches.begin(), branches.end(), [&](int a, int b) {
    return t.size[static_cast<std::size_t>(a)] < t.size[static_cast<std::size_t>(b)];
  });
  std::vector<int> lower;
  for (int b : branches)
    if (b != spine) lower.push_back(b);
  Eigen::Vector3d legs_at = Eigen::Vector3d::Zero();
  for (int b : lower) legs_at += t.centroid[static_cast<std::size_t>(b)];
  legs_at /= static_cast<double>(lower.size());
  out.up = snap(t.centroid[static_cast<std::size_t>(spine)] - legs_at);
  std::sort(lower.begin(), lower.end(), [&](int a, int b) {
    return (t.centroid[static_cast<std::size_t>(a)] - t.at(pelvis)).dot(out.up) <
           (t.centroid[static_cast<std::size_t>(b)] - t.at(pelvis)).dot(out.up);
  });
  if (lower.size() < 2) throw Error(source + ": no legs: the pelvis \"" + t.name(pelvis) + "\" has one chain going down");
  m.joint[kPelvis] = pelvis;
  m.reasons.push_back("pelvis \"" + t.name(pelvis) + "\": the first joint with three long chains below it (spine \"" +
                      t.name(spine) + "\", legs \"" + t.name(lower[0]) + "\" and \"" + t.name(lower[1]) + "\")");

  // 2. Legs; forward from the feet, left = up × forward.
  Leg legs[2] = {find_leg(t, pelvis, lower[0], out.up, source), find_leg(t, pelvis, lower[1], out.up, source)};
  Eigen::Vector3d toes = Eigen::Vector3d::Zero();
  for (const Leg& l : legs) toes += horizontal(t.at(l.foot) - t.at(l.ankle), out.up);
  if (toes.norm() < 1e-9) throw Error(source + ": cannot tell which way the skeleton faces: its feet do not point forward");
  out.forward = snap(toes, axis_of(out.up));
  out.left = out.up.cross(out.forward);
  const std::string axes[3] = {"X", "Y", "Z"};
  auto axis_name = [&](const Eigen::Vector3d& a) {
    const int i = axis_of(a);
    return std::string(a[i] < 0 ? "-" : "+") + axes[i];
  };
  m.reasons.push_back("up " + axis_name(out.up) + " (legs below the spine), forward " + axis_name(out.forward) +
                      " (the way the feet point), left " + axis_name(out.left));
  int leg_side[2];
  for (int i = 0; i < 2; ++i) leg_side[i] = (t.at(legs[i].hip) - t.at(pelvis)).dot(out.left) > 0 ? 1 : -1;
  if (leg_side[0] == leg_side[1]) {
    // Both on one side of the pelvis by the rest pose: the names decide.
    const int named = side_of_name(t.name(legs[0].hip));
    if (named == 0) throw Error(source + ": cannot tell the left leg from the right (both hips on one side, no L/R in the names)");
    leg_side[0] = named;
    leg_side[1] = -named;
  }
  for (int i = 0; i < 2; ++i) {
    const Leg& l = legs[i];
    const bool left = leg_side[i] > 0;
    m.joint[left ? kLeftHip : kRightHip] = l.hip;
    m.joint[left ? kLeftKnee : kRightKnee] = l.knee;
    m.joint[left ? kLeftAnkle : kRightAnkle] = l.ankle;
    m.joint[left ? kLeftFoot : kRightFoot] = l.foot;
    std::string line = side_word(leg_side[i]) + " leg: hip \"" + t.name(l.hip) + "\", knee \"" + t.name(l.knee) +
                       "\", ankle \"" + t.name(l.ankle) + "\" (the chain turns forward there), foot \"" +
                       t.name(l.foot) + "\"";
    const int named = side_of_name(t.name(l.hip));
    if (named != 0 && named != leg_side[i]) line += " — its name says " + side_word(named) + "; the rest pose decides";
    m.reasons.push_back(line);
  }

  // 3. Up the spine to the chest, where two arms branch off sideways.
  auto arms_at = [&](int j, std::vector<int>* arms) {
    arms->clear();
    int l = 0, r = 0;
    for (int c : t.children[static_cast<std::size_t>(j)]) {
      if (t.depth[static_cast<std::size_t>(c)] < 3) continue;
      const Eigen::Vector3d d = t.centroid[static_cast<std::size_t>(c)] - t.at(j);
      if (horizontal(d, out.up).norm() <= 0.5 * std::abs(d.dot(out.up))) continue;
      arms->push_back(c);
      (d.dot(out.left) > 0 ? l : r) += 1;
    }
    return l >= 1 && r >= 1;
  };
  int chest = -1;
  std::vector<int> arms;
  for (int j = spine; j >= 0;) {
    if (arms_at(j, &arms)) {
      chest = j;
      break;
    }
    const auto& ch = t.children[static_cast<std::size_t>(j)];
    if (ch.empty()) break;
    j = *std::max_element(ch.begin(), ch.end(), [&](int a, int b) {
      return t.size[static_cast<std::size_t>(a)] < t.size[static_cast<std::size_t>(b)];
    });
  }
  if (chest < 0) throw Error(source + ": no chest found up the spine from \"" + t.name(spine) + "\": no joint where two arms branch off sideways");
  m.joint[kSpine3] = chest;
  const std::vector<int> torso = t.between(pelvis, chest);  // ends with the chest
  std::vector<int> mid(torso.begin(), torso.end() - 1);
  std::string spine_line = "spine: chest \"" + t.name(chest) + "\" (the arms branch there)";
  if (mid.size() >= 2) {
    // spine1 and spine2 nearest a third and two thirds of the way.
    std::vector<double> along{0.0};
    for (std::size_t i = 0; i < torso.size(); ++i)
      along.push_back(along.back() + (t.at(torso[i]) - t.at(i == 0 ? pelvis : torso[i - 1])).norm());
    const double total = along.back();
    auto nearest = [&](double target, std::size_t from) {
      std::size_t best = from;
      for (std::size_t i = from; i < mid.size(); ++i)
        if (std::abs(along[i + 1] - target) < std::abs(along[best + 1] - target)) best = i;
      return best;
    };
    std::size_t s1 = nearest(total / 3, 0);
    if (s1 + 1 >= mid.size()) s1 = mid.size() - 2;
    const std::size_t s2 = nearest(2 * total / 3, s1 + 1);
    m.joint[kSpine1] = mid[s1];
    m.joint[kSpine2] = mid[s2];
    spine_line += ", spine1 \"" + t.name(mid[s1]) + "\", spine2 \"" + t.name(mid[s2]) + "\"";
  } else if (mid.size() == 1) {
    m.joint[kSpine1] = mid[0];
    set_virtual(m, kSpine2, chest, 0.5);
    spine_line += ", spine1 \"" + t.name(mid[0]) + "\", spine2 virtual (halfway to the chest)";
  } else {
    set_virtual(m, kSpine1, chest, 1.0 / 3);
    set_virtual(m, kSpine2, chest, 2.0 / 3);
    spine_line += ", spine1 and spine2 virtual (a third and two thirds of the way to the chest)";
  }
  m.reasons.push_back(spine_line);

  // 4. Neck and head: the chest's child chain going up.
  int up_child = -1;
  double highest = 0;
  for (int c : t.children[static_cast<std::size_t>(chest)]) {
    if (std::find(arms.begin(), arms.end(), c) != arms.end()) continue;
    const double hgt = (t.centroid[static_cast<std::size_t>(c)] - t.at(chest)).dot(out.up);
    if (hgt > highest) {
      highest = hgt;
      up_child = c;
    }
  }
  if (up_child < 0) throw Error(source + ": no neck or head above the chest \"" + t.name(chest) + "\"");
  std::vector<int> neck_path = t.main_path(up_child);
  while (neck_path.size() > 1 && end_like(t.name(neck_path.back()))) neck_path.pop_back();
  int head = -1;
  for (int j : neck_path)
    if (has_word(words(t.name(j)), {"head"})) {
      head = j;
      break;
    }
  if (head < 0) {
    // The chain's last joint; but a last joint much farther from the one before than that
    // one from its own parent is the top of the head (an end joint without an end name).
    head = neck_path.back();
    const std::size_t z = neck_path.size();
    if (z >= 3 && t.children[static_cast<std::size_t>(head)].empty() &&
        (t.at(neck_path[z - 1]) - t.at(neck_path[z - 2])).norm() > 1.4 * (t.at(neck_path[z - 2]) - t.at(neck_path[z - 3])).norm())
      head = neck_path[z - 2];
  }
  m.joint[kHead] = head;
  if (head != neck_path[0]) {
    m.joint[kNeck] = neck_path[0];
    m.reasons.push_back("neck \"" + t.name(neck_path[0]) + "\", head \"" + t.name(head) + "\"");
  } else {
    set_virtual(m, kNeck, head, 0.5);
    m.reasons.push_back("head \"" + t.name(head) + "\", neck virtual (halfway from the chest)");
  }

  // 5. Arms: the lateral chains of the chest, left by the rest pose.
  std::vector<int> left_arms, right_arms;
  for (int a : arms) ((t.centroid[static_cast<std::size_t>(a)] - t.at(chest)).dot(out.left) > 0 ? left_arms : right_arms).push_back(a);
  auto biggest = [&](const std::vector<int>& v) {
    return *std::max_element(v.begin(), v.end(), [&](int a, int b) {
      return t.size[static_cast<std::size_t>(a)] < t.size[static_cast<std::size_t>(b)];
    });
  };
  for (int side : {1, -1}) {
    const Arm a = find_arm(t, biggest(side > 0 ? left_arms : right_arms), source, side_word(side));
    const bool left = side > 0;
    const int collar = left ? kLeftCollar : kRightCollar;
    m.joint[left ? kLeftShoulder : kRightShoulder] = a.shoulder;
    m.joint[left ? kLeftElbow : kRightElbow] = a.elbow;
    m.joint[left ? kLeftWrist : kRightWrist] = a.wrist;
    std::string line = side_word(side) + " arm: ";
    if (a.collar >= 0) {
      m.joint[static_cast<std::size_t>(collar)] = a.collar;
      line += "collar \"" + t.name(a.collar) + "\", ";
    } else {
      set_virtual(m, collar, a.shoulder, 0.5);
      line += "collar virtual (halfway from the chest), ";
    }
    line += "shoulder \"" + t.name(a.shoulder) + "\", elbow \"" + t.name(a.elbow) + "\", wrist \"" + t.name(a.wrist) + "\"";
    const int named = side_of_name(t.name(a.shoulder));
    if (named != 0 && named != side) line += " — its name says " + side_word(named) + "; the rest pose decides";
    m.reasons.push_back(line);
  }
  return out;
}

// The nearest mapped (or virtual) ancestor of joint k must be where its parent is.
void check_hierarchy(const SkeletonMapping& m, const BvhFile& f, const std::string& source) {
  auto name = [&](int j) { return f.joints[static_cast<std::size_t>(j)].name; };
  std::vector<int> used;
  for (int k = 0; k < kJoints; ++k) {
    const int j = m.joint[static_cast<std::size_t>(k)];
    if (j < 0) continue;
    if (std::find(used.begin(), used.end(), j) != used.end())
      throw Error(source + ": joint \"" + name(j) + "\" is mapped twice (the second time as " +
                  kJointNames[static_cast<std::size_t>(k)] + ")");
    used.push_back(j);
  }
  // Where each of the 22 starts in the file: its joint, or the start of its virtual bone.
  auto anchor_of = [&](int k) {
    const int j = m.joint[static_cast<std::size_t>(k)];
    return j >= 0 ? j : f.joints[static_cast<std::size_t>(m.bone_end[static_cast<std::size_t>(k)])].parent;
  };
  for (int k = 1; k < kJoints; ++k) {
    const int p = kJointParents[static_cast<std::size_t>(k)];
    if (m.is_virtual(k)) {
      // A virtual joint turns with its bone's start, which is its parent's joint or start.
      if (anchor_of(k) != anchor_of(p))
        throw Error(source + ": virtual " + std::string(kJointNames[static_cast<std::size_t>(k)]) +
                    " does not sit on a bone leaving " + kJointNames[static_cast<std::size_t>(p)]);
      continue;
    }
    int a = f.joints[static_cast<std::size_t>(m.joint[static_cast<std::size_t>(k)])].parent;
    while (a >= 0 && std::find(used.begin(), used.end(), a) == used.end()) a = f.joints[static_cast<std::size_t>(a)].parent;
    const int want = anchor_of(p);
    if (a != want)
      throw Error(source + ": joint \"" + name(m.joint[static_cast<std::size_t>(k)]) + "\" (" +
                  kJointNames[static_cast<std::size_t>(k)] + ") is not below \"" + name(want) + "\" (" +
                  kJointNames[static_cast<std::size_t>(p)] + ") in the hierarchy");
  }
}

// File axes → Waymark's from the mapped joints' rest positions (up: pelvis → head; forward:
// the feet).
Eigen::Matrix3d axes_of(const SkeletonMapping& m, const BvhFile& f) {
  const Tree t(f);
  auto at = [&](int k) { return t.at(m.joint[static_cast<std::size_t>(k)]); };
  const Eigen::Vector3d up = snap(at(kHead) - at(kPelvis));
  Eigen::Vector3d toes = horizontal(at(kLeftFoot) - at(kLeftAnkle), up) + horizontal(at(kRightFoot) - at(kRightAnkle), up);
  if (toes.norm() < 1e-9) toes = horizontal(at(kLeftHip) - at(kRightHip), up).cross(up);  // left × up = forward
  if (toes.norm() < 1e-9) return Eigen::Matrix3d::Identity();
  const Eigen::Vector3d fwd = snap(toes, axis_of(up)), left = up.cross(fwd);
  Eigen::Matrix3d c;
  c.row(0) = left.transpose();
  c.row(1) = up.transpose();
  c.row(2) = fwd.transpose();
  return c;
}

}  // namespace

JointMapOverrides read_joint_map(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open the joint map");
  std::stringstream ss;
  ss << in.rdbuf();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    throw Error(path.string() + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_object()) throw Error(path.string() + ": a joint map is a JSON object {\"left_wrist\": \"hand_l\", ...}");
  JointMapOverrides o;
  o.source = path.string();
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (joint_index(it.key()) < 0) {
      std::string names;
      for (const char* n : kJointNames) names += (names.empty() ? "" : ", ") + std::string(n);
      throw Error(path.string() + ": \"" + it.key() + "\" is not one of the 22 joints (" + names + ")");
    }
    if (!it.value().is_string() || it.value().get<std::string>().empty())
      throw Error(path.string() + ": " + it.key() + ": expected the file's joint name (a string)");
    o.joints[it.key()] = it.value().get<std::string>();
  }
  return o;
}

SkeletonMapping map_skeleton(const BvhFile& file, const std::string& source, const JointMapOverrides* overrides) {
  if (file.joints.empty()) throw Error(source + ": the hierarchy is empty");
  SkeletonMapping m;
  m.joint.fill(-1);
  m.bone_end.fill(-1);
  m.fraction.fill(0.0);
  const bool full_map = overrides && overrides->joints.size() == static_cast<std::size_t>(kJoints);
  std::string auto_error;
  if (!full_map) {
    // 1. A known naming, as it is.
    std::vector<std::string> norm;
    for (const auto& j : file.joints) norm.push_back(normalized(j.name));
    SkeletonMapping closest = m;  // the naming that maps the most joints
    int closest_count = -1;
    std::string closest_name;
    for (const Naming& nm : namings()) {
      SkeletonMapping t = m;
      int count = 0;
      for (int k = 0; k < kJoints; ++k) {
        for (const char* cand : nm.candidates[static_cast<std::size_t>(k)]) {
          for (std::size_t b = 0; b < norm.size() && t.joint[static_cast<std::size_t>(k)] < 0; ++b)
            if (norm[b] == cand) t.joint[static_cast<std::size_t>(k)] = static_cast<int>(b);
          if (t.joint[static_cast<std::size_t>(k)] >= 0) break;
        }
        count += t.joint[static_cast<std::size_t>(k)] >= 0;
      }
      if (count > closest_count) {
        closest_count = count;
        closest = t;
        closest_name = nm.name;
      }
      if (count < kJoints) continue;
      try {
        check_hierarchy(t, file, source);
      } catch (const Error&) {
        continue;
      }
      t.method = std::string("names (") + nm.name + ")";
      t.reasons.push_back(std::string("every joint by the ") + nm.name + " naming");
      m = t;
      break;
    }
    // 2. Else by structure.
    if (m.method.empty()) {
      try {
        m = map_by_structure(file, source).m;
        // A naming that knows most joints but gives one of them another part than the
        // structure does: the file lacks a joint the naming expects (a hand, say), and the
        // structure shifted the chain. Say what is missing rather than guess.
        if (closest_count >= kJoints - 4) {
          std::string missing, moved;
          for (int k = 0; k < kJoints; ++k) {
            const int b = closest.joint[static_cast<std::size_t>(k)];
            if (b < 0) {
              missing += (missing.empty() ? "" : ", ") + std::string(kJointNames[static_cast<std::size_t>(k)]);
              continue;
            }
            const auto it = std::find(m.joint.begin(), m.joint.end(), b);
            if (it != m.joint.end() && it - m.joint.begin() != k)
              moved += (moved.empty() ? "" : "; ") + std::string("\"") + file.joints[static_cast<std::size_t>(b)].name +
                       "\" is " + kJointNames[static_cast<std::size_t>(k)] + " by its name but " +
                       kJointNames[static_cast<std::size_t>(it - m.joint.begin())] + " by the structure";
          }
          if (!moved.empty()) {
            m = closest;
            m.joint.fill(-1);
            m.method.clear();
            auto_error = source + ": skeleton cannot be mapped to the 22 joints (closest naming \"" + closest_name +
                         "\"); missing: " + missing + " (" + moved + ")";
          }
        }
      } catch (const Error& e) {
        auto_error = e.what();
        // Nearly a known naming: say which of its joints are missing (the structure's reason
        // after it).
        if (closest_count >= kJoints - 4) {
          std::string missing;
          for (int k = 0; k < kJoints; ++k)
            if (closest.joint[static_cast<std::size_t>(k)] < 0)
              missing += (missing.empty() ? "" : ", ") + std::string(kJointNames[static_cast<std::size_t>(k)]);
          std::string why = auto_error;
          if (why.rfind(source + ": ", 0) == 0) why = why.substr(source.size() + 2);
          auto_error = source + ": skeleton cannot be mapped to the 22 joints (closest naming \"" + closest_name +
                       "\"); missing: " + missing + " (by its structure: " + why + ")";
        }
      }
    }
    if (m.method.empty() && !overrides)
      throw Error(auto_error + " (--joint-map FILE.json can name the joints: {\"left_wrist\": \"hand_l\", ...})");
  }
  // 3. The joint map on top.
  if (overrides && !overrides->joints.empty()) {
    for (const auto& [ours, theirs] : overrides->joints) {
      int found = -1;
      for (std::size_t b = 0; b < file.joints.size() && found < 0; ++b)
        if (file.joints[b].name == theirs) found = static_cast<int>(b);
      for (std::size_t b = 0; b < file.joints.size() && found < 0; ++b)
        if (normalized(file.joints[b].name) == normalized(theirs)) found = static_cast<int>(b);
      if (found < 0) throw Error(overrides->source + ": " + ours + ": \"" + theirs + "\" is not a joint of " + source);
      const auto k = static_cast<std::size_t>(joint_index(ours));
      m.joint[k] = found;
      m.bone_end[k] = -1;
      m.fraction[k] = 0;
    }
    for (int k = 0; k < kJoints; ++k)
      if (m.joint[static_cast<std::size_t>(k)] < 0 && m.bone_end[static_cast<std::size_t>(k)] < 0)
        throw Error(overrides->source + ": " + kJointNames[static_cast<std::size_t>(k)] + " is not in the joint map, and " +
                    (auto_error.empty() ? std::string("the skeleton was not mapped") : auto_error));
    m.method = m.method.empty() ? "joint map" : m.method + " + joint map";
    m.reasons.push_back(std::to_string(overrides->joints.size()) + " joint(s) from " + overrides->source);
  }
  check_hierarchy(m, file, source);
  m.to_waymark = axes_of(m, file);
  return m;
}

}  // namespace waymark
