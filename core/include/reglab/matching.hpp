#pragma once
// Descriptor matching in descriptor space: exact kNN, mutual check, ratio test.
// Aligners call this; they do not reimplement it.
#include <vector>

#include "reglab/types.hpp"

namespace reglab {

struct MatchOptions {
  int k = 1;            // candidates kept per source descriptor
  bool mutual = false;  // keep (i, j) only when i is also j's nearest source
  float ratio = 1.0f;   // Lowe's ratio test d1/d2 < ratio; 1 disables it
  int threads = 0;      // 0 = the calling thread's share of the budget (reglab/threads.hpp)
};

// For every valid source descriptor, its k nearest valid target descriptors,
// nearest first, ties to the lower index (exact, L2: each source meets only the
// targets within reach of it along the descriptors' first principal axis, which
// gives the answer of comparing it with all of them). Invalid descriptors get an
// empty list.
std::vector<std::vector<Correspondence>> knn_match(const Descriptors& source, const Descriptors& target, int k,
                                                   int threads = 0);

// Correspondences after the mutual check and ratio test; with k > 1 (and no
// mutual/ratio filtering) every candidate is returned. The mutual check's nearest
// source of each first candidate comes from a search the other way round with the
// forward search's distance bits (ties to the lower index either way).
std::vector<Correspondence> match(const Descriptors& source, const Descriptors& target, const MatchOptions& options);

}  // namespace reglab
