#pragma once
// The plugin interfaces. Every method is const; inputs by const reference,
// results by value. Implementations must be safe to call from several threads.
#include <cstddef>
#include <optional>

#include "reglab/params.hpp"
#include "reglab/types.hpp"

namespace reglab {

enum class Kind { Source, Filter, Detector, Descriptor, Aligner, Refiner };
const char* to_string(Kind k);
std::optional<Kind> kind_from_string(const std::string& s);

class PluginObject {
 public:
  virtual ~PluginObject();
};

class Source : public PluginObject {
 public:
  static constexpr Kind kind = Kind::Source;
  // Sources are the one stateful kind: next() advances the stream.
  virtual std::optional<Frame> next() = 0;
  virtual std::optional<size_t> size() const = 0;
};

class Filter : public PluginObject {
 public:
  static constexpr Kind kind = Kind::Filter;
  virtual Frame apply(const Frame& frame) const = 0;
  // The edge of the voxels this filter samples the cloud onto, as given (metres
  // or "Nres"), when it is a voxel grid; nullopt otherwise. A study takes its
  // default tolerances from it (matching's tau = 2 x a metric leaf).
  virtual std::optional<Length> voxel_leaf() const { return std::nullopt; }
};

class Detector : public PluginObject {
 public:
  static constexpr Kind kind = Kind::Detector;
  virtual Keypoints detect(const Frame& frame) const = 0;
};

class Descriptor : public PluginObject {
 public:
  static constexpr Kind kind = Kind::Descriptor;
  virtual Descriptors describe(const Frame& frame, const Keypoints& keypoints) const = 0;
};

class Aligner : public PluginObject {
 public:
  static constexpr Kind kind = Kind::Aligner;
  virtual AlignResult align(const FeatureSet& source, const FeatureSet& target) const = 0;
};

class Refiner : public PluginObject {
 public:
  static constexpr Kind kind = Kind::Refiner;
  virtual RefineResult refine(const Frame& source, const Frame& target, const Eigen::Isometry3d& T_init) const = 0;
  // The distance within which it pairs points, in metres, for frames of this
  // resolution; nullopt when it has none. The sequence engine's information
  // matrices pair at it (3 x resolution without one).
  virtual std::optional<double> correspondence_distance_m(double /*resolution*/) const { return std::nullopt; }
};

}  // namespace reglab
