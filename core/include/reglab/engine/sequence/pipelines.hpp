#pragma once
// The pipelines a sequence runs, made once from the one the user gave: that one
// with the refiner's degeneracy probe on (unless the pipeline sets it), and the
// refiner alone (no preprocessing, no coarse stages), which registers frames that
// pipeline prepared from a guess.
#include <optional>

#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"
#include "reglab/engine/sequence/options.hpp"

namespace reglab {

class SequencePipelines {
 public:
  // Throws InputError for a pipeline the options cannot run (no refiner where one
  // is needed, neither coarse stages nor a refiner).
  SequencePipelines(const Pipeline& given, const Registry& registry, const SequenceOptions& options);
  SequencePipelines(const SequencePipelines&) = delete;
  SequencePipelines& operator=(const SequencePipelines&) = delete;

  const Pipeline& full() const { return probing_ ? *probing_ : given_; }  // preprocesses every frame
  const Pipeline* refine_only() const { return refine_only_ ? &*refine_only_ : nullptr; }  // null without a refiner
  const Pipeline& odometry() const { return coarse_odometry_ ? full() : *refine_only_; }   // prepares and registers views
  bool has_coarse() const { return has_coarse_; }            // detector, descriptor and aligner
  bool coarse_odometry() const { return coarse_odometry_; }  // the odometry uses them (not --no-coarse)
  // the keyframes are described for loop closure, which uses the coarse stages when
  // there are any (--no-coarse is about odometry)
  bool describe_keyframes() const { return describe_keyframes_; }
  // The refiner's pairing distance at this resolution (Refiner::
  // correspondence_distance_m: an ICP refiner's max_correspondence_distance; 3 x
  // resolution without one): the information matrices' pairing distance.
  double max_correspondence(double resolution) const;
  // What a keyframe keeps of a prepared view for loop closure: the view, described
  // by the coarse stages when the odometry did not describe it, without
  // descriptors when nothing registers it by them.
  PreparedFrame for_loop_closure(const PreparedFrame& view, double resolution, double coarse_resolution) const;

 private:
  const Pipeline& given_;
  std::optional<Pipeline> probing_, refine_only_;
  bool has_coarse_ = false, coarse_odometry_ = false, describe_keyframes_ = false;
};

}  // namespace reglab
