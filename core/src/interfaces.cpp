#include "reglab/interfaces.hpp"

namespace reglab {

PluginObject::~PluginObject() = default;

const char* to_string(Kind k) {
  switch (k) {
    case Kind::Source: return "source";
    case Kind::Filter: return "filter";
    case Kind::Detector: return "detector";
    case Kind::Descriptor: return "descriptor";
    case Kind::Aligner: return "aligner";
    case Kind::Refiner: return "refiner";
  }
  return "?";
}

std::optional<Kind> kind_from_string(const std::string& s) {
  for (Kind k : {Kind::Source, Kind::Filter, Kind::Detector, Kind::Descriptor, Kind::Aligner, Kind::Refiner})
    if (s == to_string(k)) return k;
  return std::nullopt;
}

}  // namespace reglab
