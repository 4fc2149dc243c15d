// Voxel-grid downsampling: one point per occupied voxel, the centroid of its
// points (positions, colours and normals averaged), as PCL's VoxelGrid: the same
// cells (floor of the coordinate over the leaf, in float), the same averaging
// (pcl::CentroidPoint), the same output order (z, then y, then x cell).
//
// Not PCL's VoxelGrid itself (issue 20). It reads the whole camera frame (307
// thousand pixels for one Kinect capture) to keep a few thousand points: its
// passes over that frame (bounds, cell numbers, a sort of every point by cell,
// the sums) were 80 % of the default pipeline's preprocessing on a small scene.
// Here one pass sums each point into its voxel, found in a hash table of the
// occupied voxels, or without a lookup when it is the previous point's (a
// camera's neighbouring pixels share voxels); only the voxels are sorted. A
// voxel's points are summed in input order, PCL's in its sort's order: the
// centroids agree to float rounding (tests/pipeline). And the table holds
// occupied voxels only, where PCL numbers the cells of the bounding box in 32
// bits and returns its input unfiltered when they do not fit (one far point, a
// tiny leaf).
//
// The plugins that use PCL's templates compile them from their headers
// (PCL_NO_PRECOMPILE): loading libpcl_filters and the four libraries it needs,
// for the VoxelGrid this plugin took from it then, was 27 of the default
// pipeline's 70 ms of start-up.
#include <Eigen/Core>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <vector>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

// A voxel's cell: x, y, z and 0, as int32 (see kMaxCell).
using Cell = Eigen::Array4i;

// Four floats as one value (GCC's vector extension: one SSE2 addition on
// x86-64, four scalar ones elsewhere): a voxel's running sums.
using Lanes = float __attribute__((vector_size(4 * sizeof(float))));
using Bytes = std::uint8_t __attribute__((vector_size(4)));

inline Lanes lanes_of(const float* v) {
  Lanes l;
  std::memcpy(&l, v, sizeof l);
  return l;
}

// The running sums of a voxel's points, as pcl::CentroidPoint<PointXYZRGBNormal>
// keeps them (xyz, the normal's four floats, curvature, the colour channels as
// floats; each summed in float), four lanes at a time.
struct Sums {
  Lanes xyz = {0, 0, 0, 0};     // lane 3 unused
  Lanes normal = {0, 0, 0, 0};  // normal_x, normal_y, normal_z, data_n[3]
  Lanes bgra = {0, 0, 0, 0};    // the colour bytes in memory order: b, g, r, a
  float curvature = 0;
  std::uint32_t count = 0;

  void add(const reglab::Point& p) {
    xyz += lanes_of(p.data);
    normal += lanes_of(p.data_n);
#if defined(__SSE2__)
    // the four colour bytes widened to four int32 lanes, then to float
    const __m128i zero = _mm_setzero_si128();
    const __m128i bytes = _mm_cvtsi32_si128(static_cast<int>(p.rgba));
    bgra += reinterpret_cast<Lanes>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_unpacklo_epi8(bytes, zero), zero)));
#else
    Bytes colour;
    std::memcpy(&colour, &p.rgba, sizeof colour);
    bgra += __builtin_convertvector(colour, Lanes);  // each byte to a float, exactly
#endif
    curvature += p.curvature;
    ++count;
  }
  // CentroidPoint::get's arithmetic: sums over the count (as float), the normal
  // normalised as a 4-vector, each colour channel's mean truncated
  reglab::Point centroid() const {
    reglab::Point q;
    const auto n = static_cast<float>(count);
    q.x = xyz[0] / n, q.y = xyz[1] / n, q.z = xyz[2] / n;
    q.getNormalVector4fMap() = Eigen::Vector4f(normal[0], normal[1], normal[2], normal[3]).normalized();
    q.curvature = curvature / n;
    q.rgba = static_cast<std::uint32_t>(bgra[3] / n) << 24 | static_cast<std::uint32_t>(bgra[2] / n) << 16 |
             static_cast<std::uint32_t>(bgra[1] / n) << 8 | static_cast<std::uint32_t>(bgra[0] / n);
    return q;
  }
};

// One occupied voxel: its cell and its points' sums.
struct Voxel {
  Sums sums;
  Cell cell;
  explicit Voxel(const Cell& c) : cell(c) {}
};

// Cells are clamped to +-2^30 (an int32 with room): a point farther than 2^30
// leaves (107 km at the smallest leaf, 0.1 mm; 21 000 km at 2 cm) shares the
// outermost voxel of its direction with any other such point.
constexpr float kMaxCell = 1073741824.0f;

// PCL's cell of p, floor(coordinate * inverse) in float, for x, y and z at once
// (four lanes, the fourth set to 0); clamped to +-kMaxCell, which keeps the
// conversion defined for the infinite products of huge finite coordinates.
Cell cell_of(const reglab::Point& p, float inverse) {
  Cell c;
#if defined(__SSE2__)
  // x86-64's baseline has no floor instruction (SSE4.1's roundps): truncate,
  // then step down where that rounded up (negative fractions); exact, as every
  // clamped value fits an int32
  const __m128 v = _mm_min_ps(_mm_max_ps(_mm_mul_ps(_mm_loadu_ps(p.data), _mm_set1_ps(inverse)),
                                         _mm_set1_ps(-kMaxCell)),
                              _mm_set1_ps(kMaxCell));
  const __m128i t = _mm_cvttps_epi32(v);
  // the fourth lane set to 0 in the register: one 16-byte store, which the
  // comparison's 16-byte load takes straight from the store buffer
  _mm_storeu_si128(reinterpret_cast<__m128i*>(c.data()),
                   _mm_and_si128(_mm_add_epi32(t, _mm_castps_si128(_mm_cmpgt_ps(_mm_cvtepi32_ps(t), v))),
                                 _mm_set_epi32(0, -1, -1, -1)));
#else
  for (int a = 0; a < 3; ++a) c[a] = static_cast<int>(std::floor(std::clamp(p.data[a] * inverse, -kMaxCell, kMaxCell)));
  c[3] = 0;  // whatever the point's fourth float holds
#endif
  return c;
}

// reglab::is_finite, inline: x, y and z tested in one comparison (|v| <= FLT_MAX
// is false for an infinity and for NaN)
inline bool finite(const reglab::Point& p) {
#if defined(__SSE2__)
  const __m128 magnitude = _mm_and_ps(_mm_loadu_ps(p.data), _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)));
  return (_mm_movemask_ps(_mm_cmple_ps(magnitude, _mm_set1_ps(std::numeric_limits<float>::max()))) & 7) == 7;
#else
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
#endif
}

inline bool same_cell(const Cell& a, const Cell& b) {
#if defined(__SSE2__)
  const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a.data()));
  const __m128i y = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b.data()));
  return _mm_movemask_epi8(_mm_cmpeq_epi32(x, y)) == 0xffff;
#else
  return (a == b).all();
#endif
}

// The previous point's cell as bounds on a point's coordinates over the leaf:
// floor(v) == c exactly when c <= v < c + 1, which holds in float for |c| < 2^24
// (c and c + 1 exact). Testing the bounds is half the work of computing a cell
// and comparing it (a camera's pixels mostly stay in their neighbour's voxel);
// NaN and infinite coordinates fail it, as do cells beyond 2^24 (bounds empty):
// those points take the full test.
class CellBounds {
 public:
  void set(const Cell& c) {
    const bool exact = (c.abs() < (1 << 24)).all();
    for (int a = 0; a < 4; ++a) {
      lo_[a] = exact ? static_cast<float>(c[a]) : std::numeric_limits<float>::infinity();
      hi_[a] = exact ? static_cast<float>(c[a]) + 1.0f : -std::numeric_limits<float>::infinity();
    }
  }
  // whether p lies in the cell (x, y and z)
  bool holds(const reglab::Point& p, float inverse) const {
#if defined(__SSE2__)
    const __m128 v = _mm_mul_ps(_mm_loadu_ps(p.data), _mm_set1_ps(inverse));  // cell_of's product
    const __m128 in = _mm_and_ps(_mm_cmpge_ps(v, _mm_loadu_ps(lo_)), _mm_cmplt_ps(v, _mm_loadu_ps(hi_)));
    return (_mm_movemask_ps(in) & 7) == 7;
#else
    for (int a = 0; a < 3; ++a) {
      const float v = p.data[a] * inverse;
      if (!(v >= lo_[a] && v < hi_[a])) return false;
    }
    return true;
#endif
  }

 private:
  float lo_[4] = {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
                  std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity()};
  float hi_[4] = {-std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                  -std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()};
};

// The occupied voxels, found by cell: open addressing (linear probing) over a
// power-of-two table of indices into `voxels`, at most half full.
class VoxelTable {
 public:
  std::vector<Voxel> voxels;

  // The index of the voxel of `c`, added when new.
  std::uint32_t find_or_add(const Cell& c) {
    for (size_t s = slot(c);; s = (s + 1) & mask_) {
      const std::uint32_t v = slots_[s];
      if (v == kEmpty) break;
      if ((voxels[v].cell == c).all()) return v;
    }
    if (2 * (voxels.size() + 1) > slots_.size()) grow();
    const auto v = static_cast<std::uint32_t>(voxels.size());
    voxels.emplace_back(c);
    place(v);
    return v;
  }

 private:
  static constexpr std::uint32_t kEmpty = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> slots_ = std::vector<std::uint32_t>(1024, kEmpty);
  size_t mask_ = 1023;
  int shift_ = 64 - 10;  // 64 - log2(slots_.size())

  // the cell's coordinates mixed, then Fibonacci hashing: the slot is the top
  // bits of a multiplication, which depend on every bit of the key
  size_t slot(const Cell& c) const {
    const std::uint64_t h = static_cast<std::uint64_t>(static_cast<std::uint32_t>(c[0])) * 0x9e3779b97f4a7c15ULL ^
                            static_cast<std::uint64_t>(static_cast<std::uint32_t>(c[1])) * 0xc2b2ae3d27d4eb4fULL ^
                            static_cast<std::uint64_t>(static_cast<std::uint32_t>(c[2])) * 0x165667b19e3779f9ULL;
    return static_cast<size_t>((h * 0x9e3779b97f4a7c15ULL) >> shift_);
  }
  void place(std::uint32_t v) {
    size_t s = slot(voxels[v].cell);
    while (slots_[s] != kEmpty) s = (s + 1) & mask_;
    slots_[s] = v;
  }
  void grow() {
    slots_.assign(2 * slots_.size(), kEmpty);
    mask_ = slots_.size() - 1;
    --shift_;
    for (std::uint32_t v = 0; v < voxels.size(); ++v) place(v);
  }
};

// The voxels in PCL's output order: by z cell, then y, then x. Cells lie within
// +-kMaxCell, so each offset by kMaxCell fits 32 bits unsigned: z, y, x and the
// voxel's index packed in one 128-bit key, most significant first.
std::vector<std::uint32_t> pcl_order(const std::vector<Voxel>& voxels) {
  using Key = unsigned __int128;  // compared without a branch per word
  const auto offset = [](int v) { return static_cast<Key>(static_cast<std::int64_t>(v) + (1LL << 30)); };
  std::vector<Key> keys(voxels.size());
  for (std::uint32_t i = 0; i < keys.size(); ++i) {
    const Cell& c = voxels[i].cell;
    keys[i] = offset(c[2]) << 96 | offset(c[1]) << 64 | offset(c[0]) << 32 | i;
  }
  std::sort(keys.begin(), keys.end());
  std::vector<std::uint32_t> order(keys.size());
  for (size_t i = 0; i < keys.size(); ++i) order[i] = static_cast<std::uint32_t>(keys[i]);
  return order;
}

// Sums every finite point of `rows` x `cols` points into its voxel of `table`.
// The previous point's voxel, its sums held here (in registers) while the points
// stay in it and stored back when they leave: adding into the table point after
// point was a chain of store-to-load latencies. The same additions in the same
// order.
//
// A camera frame (kOrganized: rows of pixels): a point whose voxel is not its
// left neighbour's is most often in the voxel of the pixel above it, so each
// column remembers the voxel its last point went to, and that one is tried
// before the hash table (learn17 at 2 cm: 22 thousand changes of voxel among 198
// thousand points, 63 % of them back to the row above's).
template <bool kOrganized>
void accumulate(const reglab::Point* points, size_t rows, size_t cols, float inverse, VoxelTable& table) {
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> above(kOrganized ? cols : 0, kNone);
  std::uint32_t last = kNone;
  Cell last_cell = Cell::Zero();
  CellBounds bounds;  // last_cell's (empty while there is none)
  Sums run;
  for (size_t r = 0; r < rows; ++r) {
    const reglab::Point* const row = points + r * cols;
    for (size_t column = 0; column < cols; ++column) {
      const reglab::Point& p = row[column];
      if (!bounds.holds(p, inverse)) {
        if (!finite(p)) continue;
        const Cell c = cell_of(p, inverse);
        if (last == kNone || !same_cell(c, last_cell)) {
          if (last != kNone) table.voxels[last].sums = run;
          const std::uint32_t up = kOrganized ? above[column] : kNone;
          last = up != kNone && same_cell(table.voxels[up].cell, c) ? up : table.find_or_add(c);
          last_cell = c;
          bounds.set(c);
          run = table.voxels[last].sums;
        }
      }
      if (kOrganized) above[column] = last;
      run.add(p);
    }
  }
  if (last != kNone) table.voxels[last].sums = run;
}

reglab::Cloud voxel_centroids(const reglab::Cloud& input, float leaf, unsigned min_points) {
  const float inverse = 1.0f / leaf;  // PCL's inverse_leaf_size_
  VoxelTable table;
  if (input.height > 1 && input.size() == size_t{input.width} * input.height)
    accumulate<true>(input.points.data(), input.height, input.width, inverse, table);
  else
    accumulate<false>(input.points.data(), 1, input.size(), inverse, table);
  reglab::Cloud out;
  out.reserve(table.voxels.size());
  for (const std::uint32_t i : pcl_order(table.voxels)) {
    if (table.voxels[i].sums.count < min_points) continue;
    reglab::Point q = table.voxels[i].sums.centroid();
    // CentroidPoint normalises the normal's four floats; the plugin, as it did
    // after PCL's grid, normalises its three components
    const Eigen::Vector3f n = q.getNormalVector3fMap();
    const float len = n.norm();
    if (std::isfinite(len) && len > 1e-6f) q.getNormalVector3fMap() = n / len;
    out.push_back(q);
  }
  return out;
}

class VoxelGrid : public reglab::Filter {
 public:
  explicit VoxelGrid(const reglab::Params& p)
      : leaf_(p.length("leaf")), min_points_(static_cast<unsigned>(p.integer("min_points"))) {}

  reglab::Frame apply(const reglab::Frame& frame) const override {
    if (!frame.cloud || frame.cloud->empty()) reglab::support::require_points(frame, 1, "voxel_grid");  // throws
    // not support::length_m: a leaf below the resolution is legal (it keeps every point)
    const double leaf = leaf_.metres(leaf_.in_resolution ? reglab::cloud_resolution(frame) : 0.0);
    auto out = std::make_shared<reglab::Cloud>(voxel_centroids(*frame.cloud, static_cast<float>(leaf), min_points_));
    // no voxel: no finite point, or none in a voxel with min_points (require_points
    // throws for the first; its scan, up front, read a camera frame's leading
    // invalid pixels once more)
    if (out->empty()) reglab::support::require_points(frame, 1, "voxel_grid");
    return reglab::support::with_filtered_cloud(frame, out);
  }

  std::optional<reglab::Length> voxel_leaf() const override { return leaf_; }

 private:
  // the parameters, read once
  reglab::Length leaf_;
  unsigned min_points_;
};

}  // namespace

REGLAB_PLUGIN(VoxelGrid, "voxel_grid", "1.0.0", "Voxel-grid downsampling to voxel centroids (PCL VoxelGrid)",
              {reglab::p_length("leaf", "1cm", 1e-4, 10.0, "voxel edge length"),
               reglab::p_int("min_points", 1, 1, 1e6, "voxels with fewer points are dropped")})
