#pragma once
// Feet that stay planted: contact cleanup of a generated motion (issue 14). The plants of both
// feet are scheduled together so that while the feet are low someone stands (a slow foot
// plants; while no foot stands the slower low one does; a plant ends when its foot lifts,
// moves while the other stands, or is dragged too far). A plant starts flat on the floor (the
// ankle at a real standing foot's height, the toe pitched as in the rest pose, the foot's turn
// and roll as generated) and rolls about its
// toe or heel with the generated foot's pitch; the swing between two plants of a foot is made
// anew and clears the floor; each leg is solved by two-bone IK (hip–knee–ankle, the knee
// keeping its side). Plants no step joins blend in and out over a few frames. Only hip, knee
// and ankle rotations change, and the pelvis height where a leg cannot reach its plant
// (max_pelvis_drop); the upper body stays as generated. docs/design-notes.md ("Believable
// motion") has the measurements.
#include <array>
#include <vector>

#include "motion/representation.h"
#include "motion/skeleton.h"

namespace waymark {

struct FootLockOptions {
  // A foot can stand while its label (contacts[t][3 + side] > 0.5, kContactJoints order) is
  // on and its ankle is at most this high above the floor (m). 0.14 m is the ankle's contact
  // distance of the training labels (ContactThresholds).
  double max_height = 0.14;
  // It plants when it moves slower than this on the floor plane (m/s, central difference), or
  // when no foot stands and it is the slower one. The shipped models' labels are on for nearly
  // every frame, so height and speed decide in practice. 0.3 since 2026-12-21 (was 0.5):
  // benchmark at s = 0.5, cluttered obstacle frames 2.22 → 1.76 %, FD about the same,
  // sliding +0.02-0.03; on SAMP's own takes the cleanup changes FD 3.00 → 2.26
  // (bench/cleanup_real.cpp).
  double max_speed = 0.3;
  int blend_frames = 4;  // frames to blend into and out of a plant that no step joins
  // A step (the swing between two plants of a foot) takes at least this many frames: a plant
  // that would begin sooner begins later, where the foot is then.
  int min_swing_frames = 6;
  // A standing foot whose generated ankle travels farther than this (m, floor plane) from the
  // plant hands over to the other foot, so that no plant drags a leg across the room.
  double max_travel = 0.25;
  // A swing between two plants of one foot (at most max_swing_frames long) is made anew: the
  // ankle goes from one plant to the next by a smoothstep, lifted by at least this much (m) at
  // mid-swing (a swinging foot clears the floor and stays above the standing one).
  double swing_lift = 0.06;
  int max_swing_frames = 45;
  // Hops: generated gaits lift both feet 13–19 cm for half a second while the pelvis stays at
  // its standing height (the 90th percentile of the clip's pelvis heights, within
  // hop_pelvis_band), so no foot is low enough to stand. Then (both ankles above max_height,
  // whatever the labels say) a foot may stand if its ankle is at most hop_max_height above
  // the floor: people do not hop while they walk.
  double hop_max_height = 0.30;
  double hop_pelvis_band = 0.10;
  // The pelvis may lower by up to this much (m) where a leg cannot reach its plant or swing
  // target otherwise (the generated body outruns its planted foot); 0 keeps the root as
  // generated. 6 cm stays well inside the walking band of the foot-sliding metric.
  double max_pelvis_drop = 0.06;
  // A planted foot rolls with the generated foot's pitch (at most these, degrees): toes down
  // (the heel rising before a step) about its toe joint, so the toe stays where it stands and
  // the ankle rises; toes up (the heel striking) about its heel. 0 and 0: the foot stays flat
  // for the whole plant (as before 2026-12-19). Benchmark at s = 0.5 against flat plants: FD
  // 49.6 → 49.1 held out, 41.8 → 41.2 cluttered, foot sliding 0.224 → 0.219 / 0.133 → 0.138;
  // larger heel rolls raise the landing foot's toes, so the foot leaving the floor is more
  // often the lower one the sliding metric follows: 5° 0.224 / 0.150, 10° 0.241 / 0.204 with
  // FD 49.0–48.8 (docs/benchmark/history.md, 2026-12-19, seventh session).
  double max_toe_roll_deg = 50;
  double max_heel_roll_deg = 3;
};

struct FootLockReport {
  std::size_t contacts = 0;       // locked contact intervals, both feet
  std::size_t locked_frames = 0;  // foot-frames with full weight
};

// Two-bone IK of one leg in place on `pose`'s local rotations: moves the ankle (`ankle`,
// whose parent is `knee`, whose parent is `hip`) to `target` (world), clamped to the leg's
// reach. The knee turns only about its hinge (the normal of the thigh-shin plane) to set the
// hip-ankle distance, then the leg swings about the hip by the least rotation onto the
// target; the ankle's world rotation is kept. Returns the distance (m) left between the ankle
// and the target.
double solve_leg_ik(const Skeleton& skeleton, PoseFrame& pose, int hip, int knee, int ankle,
                    const Eigen::Vector3d& target, const Eigen::Matrix3d* foot_rotation = nullptr);

// Ankle labels from the stride (issue 14, raw sliding). The trajectory stage labels both
// ankles planted on nearly every frame (its predictions sit at 0.85-0.95 for both feet while
// walking: the mean of a gait whose phase it cannot know), and the infilling network, trained
// on real labels that alternate, makes gliding feet from labels that never do. A first
// infilling pass still makes legs that stride; from its poses (`poses`, root-frame rows of
// kPoseDim, on `roots`) this reads the phase: the left ankle's lead over the right along the
// facing, smoothed over 5 frames, peaks where the left foot strikes and dips where the right
// one does (extrema beyond min_lead). A foot is planted from its strike until
// overlap × the half cycle after the other foot's; before the first strike the foot that
// strikes first swings. Both stand where the root is slower than min_speed (standing,
// sitting, lying) — as the trajectory's labels say there. Returns {left, right} per frame,
// 0 or 1 (kContactJoints 3 and 4).
struct StrideLabelOptions {
  double min_lead = 0.05;   // m: a stride's extremum (the data's strides: ±0.2-0.35 m)
  double overlap = 0.2;     // of a half cycle: double support after a strike
  double min_speed = 0.3;   // m/s, the root's speed below which both feet stand
};
std::vector<std::array<double, 2>> stride_ankle_labels(const std::vector<Vec>& poses, const std::vector<Root>& roots,
                                                       double fps, const StrideLabelOptions& options = {});

// How much a root at `floor_distance` metres from an interaction's anchor can be in that
// interaction: 1 up to kInteractionReach, 0 beyond kInteractionFade, smooth between. Nobody
// sits or lies on an object with the pelvis 1.5 m from its anchor.
constexpr double kInteractionReach = 1.0, kInteractionFade = 1.5;
double interaction_reach(double floor_distance);

// The pelvis on the seat (issue 14, "poses that fit the object"): while the interaction
// weight (sit + lie) is high the whole body moves so that the pelvis is at `anchor` (the
// anchor's pelvis target: on the surface, kPelvisOffset above it), blended in by that weight
// as place_seated_feet is. The network places its interaction pose relative to its own root,
// and the written pelvis misses the anchor by 15–50 cm. The move is smoothed over time
// (Gaussian, kAnchorMoveSigma frames), so getting on and off the seat stays a walk's speed.
// Only frames first..last (inclusive) change: one interaction of a chain. The move fades out
// with interaction_reach: a frame labelled seated far from the seat is the network's mistake,
// and moving it there teleported whole walks onto the seat (3 m, held-out reebokstep022).
// Returns the frames changed.
constexpr double kAnchorMoveSigma = 15.0;
std::size_t place_pelvis_on_anchor(MotionClip& clip, const std::vector<ActionWeights>& actions,
                                   const Eigen::Vector3d& anchor, double from = 0.5, double full = 0.8,
                                   std::size_t first = 0, std::size_t last = static_cast<std::size_t>(-1));

// Feet on the floor while seated (issue 14, "poses that fit the object"): while the sit
// weight is high, each ankle goes to the floor where a seated person's foot is — ahead of
// its hip by the thigh's length plus its leg's `knee_ahead` along the body's facing, at the ankle's
// standing height — blended in by the sit weight (none below 0.5, full from 0.8). Generated
// seated legs often stretch a metre forward into whatever stands in front of the seat.
// (Keeping the feet where they sat while the body gets up cut the office scene's obstacle
// frames by a third but cost 5 points of held-out FD: docs/benchmark/history.md, 2026-12-17.)
// Only frames first..last (inclusive) change. `generate` places them only for an interaction
// whose generated legs hit an obstacle (pipeline/generate.cpp). Returns the frames changed.
struct SeatedFeetOptions {
  // m beyond the thigh, left and right leg: shins slope a little forward (negative: feet
  // tucked back nearer the seat).
  std::array<double, 2> knee_ahead = {0.05, 0.05};
  double from = 0.5, full = 0.8;
  std::size_t first = 0, last = static_cast<std::size_t>(-1);
};
std::size_t place_seated_feet(MotionClip& clip, const std::vector<ActionWeights>& actions, double floor,
                              const SeatedFeetOptions& options = {});

FootLockReport lock_foot_contacts(MotionClip& clip, const std::vector<std::array<double, kContacts>>& contacts,
                                  double floor, const FootLockOptions& options = {});

}  // namespace waymark
