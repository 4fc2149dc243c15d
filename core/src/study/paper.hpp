#pragma once
// The paper's reference results (Amamra & Boumaza, DESIGN section 1), in one
// place: each kind's findings() compares its curves with these numbers, and the
// report prints them beside ours.
namespace reglab::paper {

// A claim with the paper's number as printed and the level it implies.
struct Claim {
  const char* claim;
  const char* paper;  // as the paper states it
  double level;       // the number a verdict compares against (SI), 0 when qualitative
};

// ---- experiment 1: detector repeatability (Fig. 2)
inline constexpr Claim kMostRepeatable = {"ISS3D is the most repeatable detector", "ISS3D best", 0};
inline constexpr Claim kLeastRepeatable = {"SUSAN is the least repeatable detector", "SUSAN worst", 0};
// ISS3D's repeatability at eps = 0.5 cm under 5 degree rotations; "near 1.0" taken as >= 0.9
inline constexpr double kIss3dEps = 0.005;
inline constexpr Claim kIss3dNearPerfect = {"ISS3D near-perfect at eps = 0.5 cm under 5 deg rotations",
                                            "near 1.0 at 0.5 cm", 0.9};
inline constexpr Claim kSift3dLargerEps = {"SIFT3D needs a larger eps (1.3 cm) to reach ISS3D's level at 0.5 cm",
                                           "1.3 cm", 0.013};

// ---- experiment 2: matching success rate over the descriptor radius (Fig. 4)
struct ComboClaim {
  const char* series;  // detector-descriptor
  double level;        // success rate under translation the paper exceeds
  const char* paper;
};
inline constexpr ComboClaim kTranslationSuccess[] = {{"iss3d-shot", 0.99, "> 0.99"}, {"iss3d-fpfh", 0.9, "> 0.90"}};
inline constexpr double kBestRadiusFrom = 0.035, kBestRadiusTo = 0.045;
inline constexpr const char* kBestRadius = "3.5-4.5 cm";

// ---- experiment 3: misalignment after coarse alignment and ICP (Fig. 5)
inline constexpr Claim kRotationMisalignment = {"misalignment under 5 deg rotations", "< 1 cm", 0.01};
struct PrefixClaim {
  const char* prefix;  // series prefix
  double level;        // metres; ours holds within twice this
  const char* paper;
};
inline constexpr PrefixClaim kTranslationMisalignment[] = {{"sift3d-fpfh", 0.02, "about 2 cm"},
                                                           {"sift3d-shot", 0.10, "about 10 cm"}};

// ---- experiment 4: cumulative error of a 36-view sequence (Fig. 6), no loop closure
struct SequenceConfig {
  const char* refiner;  // a substring of the series
  const char* variant;  // the sequence kind's variant label
  const char* label;
  double paper_m;
  const char* paper;  // as the paper prints it
};
inline constexpr SequenceConfig kSequence[] = {
    {"icp_point_to_plane", "coarse", "point-to-plane with coarse alignment", 0.18, "18 cm"},
    {"icp_point_to_point", "coarse", "point-to-point with coarse alignment", 0.98, "98 cm"},
    {"icp_point_to_plane", "no coarse", "point-to-plane without coarse alignment", 2.14, "2.14 m"},
    {"icp_point_to_point", "no coarse", "point-to-point without coarse alignment", 5.17, "5.17 m"}};
inline constexpr const char* kSequenceOrder = "18 cm < 98 cm < 2.14 m < 5.17 m";
// issue 9's goal beyond the paper: ten times better than its best, with loop closure
inline constexpr double kLoopClosureGoal_m = 0.018;

}  // namespace reglab::paper
