#include "sim.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "reglab/errors.hpp"

namespace reglab::kinect2 {

CameraIntrinsics kinect2_intrinsics() {
  CameraIntrinsics K;
  K.fx = K.fy = 365.456;
  K.cx = 254.878;
  K.cy = 205.395;
  K.width = 512;
  K.height = 424;
  K.min_depth = 0.5;
  K.max_depth = 4.5;
  return K;
}

CameraIntrinsics primesense_intrinsics() {
  CameraIntrinsics K;
  K.fx = K.fy = 525.0;
  K.cx = 319.5;
  K.cy = 239.5;
  K.width = 640;
  K.height = 480;
  K.min_depth = 0.4;
  K.max_depth = 8.0;
  return K;
}

NoiseModel NoiseModel::none() {
  NoiseModel n;
  n.axial_scale = n.lateral_px = n.flying_probability = n.dropout_scale = n.random_dropout = n.colour_sigma = 0;
  return n;
}

double sigma_z(double z, double theta) {
  constexpr double kHalfPi = 1.5707963267948966;
  // the angular term diverges at 90 degrees; pixels that steep drop out anyway
  theta = std::clamp(theta, 0.0, 88.0 * kHalfPi / 90.0);
  const double a = theta / (kHalfPi - theta);
  return 1e-3 * (1.5 - 0.5 * z + 0.3 * z * z + 0.1 * z * std::sqrt(z) * a * a);
}

struct Simulator::Embree {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  ~Embree() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {

// Standard normal quantiles at (i + 0.5) / 2^16: a table lookup per draw keeps
// the noise cheap (4 draws per 64-bit random number) and exactly Gaussian to
// 1/65536 in probability (tails beyond 4.3 sigma are cut).
const std::vector<float>& gauss_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (size_t i = 0; i < t.size(); ++i) {
      const double p = (static_cast<double>(i) + 0.5) / 65536.0;
      // inverse normal CDF: Abramowitz & Stegun 26.2.23, polished by Newton steps
      const double q = std::min(p, 1 - p), r = std::sqrt(-2 * std::log(q));
      double x = r - (2.515517 + 0.802853 * r + 0.010328 * r * r) /
                         (1 + 1.432788 * r + 0.189269 * r * r + 0.001308 * r * r * r);
      if (p < 0.5) x = -x;
      for (int k = 0; k < 20; ++k) {
        const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
        const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2 * 3.14159265358979323846);
        const double step = (cdf - p) / pdf;
        x -= step;
        if (std::abs(step) < 1e-12) break;
      }
      t[i] = static_cast<float>(x);
    }
    return t;
  }();
  return table;
}

// Draws from one row's engine: normals four at a time, uniforms two at a time.
class Draws {
 public:
  explicit Draws(uint64_t seed) : rng_(seed), table_(gauss_table().data()) {}
  float normal() {
    if (n_left_ == 0) n_bits_ = rng_(), n_left_ = 4;
    --n_left_;
    const float g = table_[n_bits_ & 0xffff];
    n_bits_ >>= 16;
    return g;
  }
  double uniform() {
    if (!u_has_) {
      u_bits_ = rng_();
      u_has_ = true;
      return static_cast<double>(u_bits_ >> 32) * (1.0 / 4294967296.0);
    }
    u_has_ = false;
    return static_cast<double>(u_bits_ & 0xffffffffu) * (1.0 / 4294967296.0);
  }

 private:
  std::mt19937_64 rng_;
  const float* table_;
  uint64_t n_bits_ = 0, u_bits_ = 0;
  int n_left_ = 0;
  bool u_has_ = false;
};

void check(RTCDevice d, const char* what) {
  const RTCError e = rtcGetDeviceError(d);
  if (e != RTC_ERROR_NONE) throw RuntimeError(std::string("kinect2: Embree failed to ") + what + " (error " + std::to_string(e) + ")");
}
}  // namespace

Simulator::Simulator(Scene scene, int threads) : scene_(std::move(scene)), threads_(std::max(1, threads)) {
  rt_ = std::make_unique<Embree>();
  // Embree picks its kernels by the CPU's vector units, and SSE4.2, AVX, AVX2 and
  // AVX-512 kernels give rays that differ in the last bits: the same seed gave
  // other views on another machine. Pinned to SSE4.2 (every x86-64 machine this
  // runs on has it; the simulation of 6 views took the same time within noise),
  // so a seed gives the same frames on every machine.
#if defined(__x86_64__)
  rt_->device = rtcNewDevice("isa=sse4.2");
#else
  rt_->device = rtcNewDevice(nullptr);
#endif
  if (!rt_->device) throw RuntimeError("kinect2: cannot create an Embree device");
  rt_->scene = rtcNewScene(rt_->device);
  rtcSetSceneBuildQuality(rt_->scene, RTC_BUILD_QUALITY_HIGH);
  RTCGeometry geom = rtcNewGeometry(rt_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  const auto& m = scene_.mesh;
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                         3 * sizeof(float), m.vertices.size()));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                            3 * sizeof(unsigned), m.triangles.size()));
  check(rt_->device, "allocate the mesh");
  for (size_t i = 0; i < m.vertices.size(); ++i)
    for (int k = 0; k < 3; ++k) vb[3 * i + k] = m.vertices[i][k];
  for (size_t i = 0; i < m.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k) ib[3 * i + k] = static_cast<unsigned>(m.triangles[i][k]);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(rt_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(rt_->scene);
  check(rt_->device, "build the scene");
}

Simulator::~Simulator() = default;

// What each pixel's ray saw: NaN depth where it hit nothing.
struct Simulator::Rays {
  std::vector<float> depth, cos_theta;
  std::vector<Eigen::Vector3f> colour;
};

Cloud::Ptr Simulator::render(const Eigen::Isometry3d& T_world_camera, const CameraIntrinsics& K,
                             const NoiseModel& noise, uint64_t seed) const {
  // Per-row engines seeded from the frame's engine: the same seed gives the
  // same frame whatever the number of threads (rows 0..H-1 for the rays, H..2H-1
  // for the sensor model).
  std::mt19937_64 frame_rng(seed);
  std::vector<uint64_t> row_seed(static_cast<size_t>(2 * K.height));
  for (auto& s : row_seed) s = frame_rng();
  return measure(cast(T_world_camera, K, noise, row_seed), K, noise, row_seed);
}

Simulator::Rays Simulator::cast(const Eigen::Isometry3d& T_world_camera, const CameraIntrinsics& K,
                                const NoiseModel& noise, const std::vector<uint64_t>& row_seed) const {
  const int W = K.width, H = K.height;
  const size_t N = static_cast<size_t>(W) * H;
  constexpr float nan = std::numeric_limits<float>::quiet_NaN();
  const Eigen::Matrix3f R = T_world_camera.linear().cast<float>();
  const Eigen::Vector3f o = T_world_camera.translation().cast<float>();
  Rays rays{std::vector<float>(N, nan), std::vector<float>(N, 1.0f),
            std::vector<Eigen::Vector3f>(N, Eigen::Vector3f::Zero())};
  std::vector<float>& depth = rays.depth;
  std::vector<float>& cos_theta = rays.cos_theta;
  std::vector<Eigen::Vector3f>& colour = rays.colour;
  const bool lateral = noise.lateral_px > 0;

#pragma omp parallel for schedule(dynamic, 8) num_threads(threads_)
  for (int v = 0; v < H; ++v) {
    Draws rng(row_seed[static_cast<size_t>(v)]);
    const float lat_px = static_cast<float>(noise.lateral_px);
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    // 16 neighbouring pixels of a row per packet: coherent rays, one BVH walk
    constexpr int P = 16;
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[P];
    Eigen::Vector3f d_centre[P], d_world[P];
    for (int u0 = 0; u0 < W; u0 += P) {
      for (int k = 0; k < P; ++k) {
        const int u = u0 + k;
        valid[k] = u < W ? -1 : 0;
        d_centre[k] = Eigen::Vector3f(static_cast<float>((u - K.cx) / K.fx), static_cast<float>((v - K.cy) / K.fy), 1.0f);
        Eigen::Vector3f d_cam = d_centre[k];
        if (lateral && u < W) {
          // lateral noise moves where a pixel samples the scene (edges shift, ~1.6 px)
          d_cam.x() += lat_px * rng.normal() / static_cast<float>(K.fx);
          d_cam.y() += lat_px * rng.normal() / static_cast<float>(K.fy);
        }
        const Eigen::Vector3f d = R * d_cam;
        d_world[k] = d;
        rh.ray.org_x[k] = o.x(), rh.ray.org_y[k] = o.y(), rh.ray.org_z[k] = o.z();
        rh.ray.dir_x[k] = d.x(), rh.ray.dir_y[k] = d.y(), rh.ray.dir_z[k] = d.z();
        rh.ray.tnear[k] = 0.0f;
        rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
        rh.ray.mask[k] = 0xffffffffu;
        rh.ray.time[k] = 0.0f;
        rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, rt_->scene, &ctx, &rh);
      for (int k = 0; k < P && u0 + k < W; ++k) {
        if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
        const size_t i = static_cast<size_t>(v) * W + u0 + k;
        const Eigen::Vector3f& d = d_world[k];
        const Eigen::Vector3f ng = Eigen::Vector3f(rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k]).normalized();
        const float tfar = rh.ray.tfar[k];
        Eigen::Vector3f hit = o + tfar * d;
        float z = tfar;  // d_cam.z == 1: the ray parameter is the depth
        if (lateral) {
          // The pixel reports the surface it sampled, at its own centre ray: a
          // smooth surface stays smooth (depth and colour), an edge moves by the jitter.
          const Eigen::Vector3f dc = R * d_centre[k];
          const float den = ng.dot(dc);
          if (std::abs(den) > 1e-3f) {
            const float t = ng.dot(hit - o) / den;
            if (t > 0 && std::abs(t - z) < 0.05f * z) z = t, hit = o + t * dc;
          }
        }
        depth[i] = z;
        cos_theta[i] = std::abs(ng.dot(d)) / d.norm();
        const unsigned prim = rh.hit.primID[k];
        Eigen::Vector3f vc = Eigen::Vector3f::Zero();
        if (!scene_.mesh.vertex_colour.empty()) {
          const auto& tri = scene_.mesh.triangles[prim];
          const auto& c = scene_.mesh.vertex_colour;
          const float hu = rh.hit.u[k], hv = rh.hit.v[k];
          vc = (1 - hu - hv) * c[static_cast<size_t>(tri[0])] + hu * c[static_cast<size_t>(tri[1])] +
               hv * c[static_cast<size_t>(tri[2])];
        }
        colour[i] = shade(scene_.materials[static_cast<size_t>(scene_.mesh.material[prim])], hit, ng, vc);
      }
    }
  }
  return rays;
}

Cloud::Ptr Simulator::measure(const Rays& rays, const CameraIntrinsics& K, const NoiseModel& noise,
                              const std::vector<uint64_t>& row_seed) const {
  const int W = K.width, H = K.height;
  constexpr float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float>& depth = rays.depth;
  auto cloud = std::make_shared<Cloud>(static_cast<uint32_t>(W), static_cast<uint32_t>(H));
  cloud->is_dense = false;
  cloud->sensor_origin_.setZero();
  cloud->sensor_orientation_.setIdentity();
  const float zmin = static_cast<float>(K.min_depth > 0 ? K.min_depth : 0.0);
  const float zmax = static_cast<float>(K.max_depth > 0 ? K.max_depth : std::numeric_limits<double>::infinity());
  const double span = std::max(1e-6, noise.grazing_end - noise.grazing_start);

#pragma omp parallel for schedule(dynamic, 8) num_threads(threads_)
  for (int v = 0; v < H; ++v) {
    Draws rng(row_seed[static_cast<size_t>(H + v)]);
    for (int u = 0; u < W; ++u) {
      const size_t i = static_cast<size_t>(v) * W + u;
      Point& p = (*cloud)[i];
      p.normal_x = p.normal_y = p.normal_z = p.curvature = nan;
      p.x = p.y = p.z = nan;
      p.r = p.g = p.b = 0;
      p.a = 255;
      float z = depth[i];
      if (!std::isfinite(z)) continue;
      if (noise.flying_probability > 0) {
        // A pixel on a depth edge integrates light from both sides: a mixed
        // depth between the two surfaces (a "flying pixel").
        float other = z, jump = 0;
        for (int dv = -1; dv <= 1; ++dv)
          for (int du = -1; du <= 1; ++du) {
            const int uu = u + du, vv = v + dv;
            if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
            const float zn = depth[static_cast<size_t>(vv) * W + uu];
            if (std::isfinite(zn) && std::abs(zn - z) > jump) jump = std::abs(zn - z), other = zn;
          }
        if (jump > noise.edge_threshold && rng.uniform() < noise.flying_probability)
          z += static_cast<float>(rng.uniform()) * (other - z);
      }
      const double theta = std::acos(std::clamp(static_cast<double>(rays.cos_theta[i]), 0.0, 1.0));
      if (noise.dropout_scale > 0 && theta > noise.grazing_start) {
        const double pr = noise.dropout_scale * std::min(1.0, (theta - noise.grazing_start) / span);
        if (rng.uniform() < pr) continue;
      }
      if (noise.random_dropout > 0 && rng.uniform() < noise.random_dropout) continue;
      if (noise.axial_scale > 0) z += static_cast<float>(noise.axial_scale * sigma_z(z, theta) * rng.normal());
      if (!(z >= zmin && z <= zmax)) continue;
      p.x = static_cast<float>((u - K.cx) * z / K.fx);
      p.y = static_cast<float>((v - K.cy) * z / K.fy);
      p.z = z;
      Eigen::Vector3f c = rays.colour[i];
      if (noise.colour_sigma > 0)
        for (int k = 0; k < 3; ++k) c[k] += static_cast<float>(noise.colour_sigma * rng.normal());
      auto to8 = [](float x) { return static_cast<uint8_t>(std::lround(255.0f * std::clamp(x, 0.0f, 1.0f))); };
      // keep one step above black: black means "no colour" in reglab
      p.r = std::max<uint8_t>(1, to8(c.x()));
      p.g = to8(c.y());
      p.b = to8(c.z());
    }
  }
  return cloud;
}

}  // namespace reglab::kinect2
