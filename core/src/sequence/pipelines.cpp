// The pipelines a sequence runs (reglab/engine/sequence/pipelines.hpp).
#include "reglab/engine/sequence/pipelines.hpp"

#include "reglab/errors.hpp"

namespace reglab {

SequencePipelines::SequencePipelines(const Pipeline& given, const Registry& registry, const SequenceOptions& o)
    : given_(given) {
  // the refiner's degeneracy probe on, unless the pipeline says otherwise
  if (const auto& refiner = given.spec().refiner; refiner && !o.degeneracy_probe.empty()) {
    const ParamTable& table = registry.require(Kind::Refiner, refiner->plugin).info->params;
    if (table.find("degeneracy_probe") && !refiner->params.given("degeneracy_probe")) {
      PipelineSpec s = given.spec();
      table.set(s.refiner->params, "degeneracy_probe", o.degeneracy_probe, s.refiner->where,
                "the sequence's degeneracy_probe");
      probing_.emplace(s, registry);
    }
  }
  const PipelineSpec& spec = full().spec();
  has_coarse_ = spec.aligner.has_value();
  if (!spec.refiner && !has_coarse_)
    throw InputError("the pipeline '" + spec.name + "' has neither coarse stages nor a refiner",
                     "add a refiner (e.g. `refiner: {icp_point_to_plane: {}}`)", {spec.file});
  if (!o.coarse && !spec.refiner)
    throw InputError("--no-coarse needs a refiner, and the pipeline '" + spec.name + "' has none",
                     "add a refiner to the pipeline or drop --no-coarse", {spec.file});
  if (o.odometry == OdometryMode::FrameToModel && !spec.refiner)
    throw InputError("frame-to-model odometry refines against the model and needs a refiner",
                     "add a refiner to the pipeline or use --odometry frame-to-frame", {spec.file});
  if (spec.refiner) {
    // frames are preprocessed once by full(); this registers them from a guess
    PipelineSpec r = spec;
    r.preprocess.clear();
    r.detector.reset();
    r.descriptor.reset();
    r.aligner.reset();
    r.name = spec.name + " (refiner only)";
    refine_only_.emplace(r, registry);
  }
  coarse_odometry_ = o.coarse && has_coarse_;
  describe_keyframes_ = o.loop_closure && has_coarse_;
}

double SequencePipelines::max_correspondence(double resolution) const {
  if (const Refiner* refiner = full().refiner())
    if (const auto d = refiner->correspondence_distance_m(resolution)) return *d;
  return 3 * resolution;
}

PreparedFrame SequencePipelines::for_loop_closure(const PreparedFrame& view, double resolution,
                                                  double coarse_resolution) const {
  if (coarse_odometry_) return view;  // described by the odometry
  if (describe_keyframes_) return full().features(view.frame, resolution, coarse_resolution);
  PreparedFrame kept = view;
  kept.descriptors = {};
  return kept;
}

}  // namespace reglab
