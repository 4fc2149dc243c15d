#include "live.hpp"

#include "reglab/errors.hpp"

#ifdef REGLAB_HAVE_FREENECT2
#include <libfreenect2/frame_listener_impl.h>
#include <libfreenect2/libfreenect2.hpp>
#include <libfreenect2/logger.h>
#include <libfreenect2/registration.h>

#include <chrono>
#include <cmath>
#include <limits>
#endif

namespace reglab::kinect2 {

#ifdef REGLAB_HAVE_FREENECT2

namespace {

class Freenect2Live : public Live {
 public:
  explicit Freenect2Live(const std::string& serial)
      : listener_(libfreenect2::Frame::Color | libfreenect2::Frame::Depth) {
    if (ctx_.enumerateDevices() == 0)
      throw InputError("kinect2 live: no Kinect V2 is connected", "plug the sensor into a USB 3 port, or use mode simulate / replay");
    const std::string s = serial.empty() ? ctx_.getDefaultDeviceSerialNumber() : serial;
    device_ = ctx_.openDevice(s);
    if (!device_) throw InputError("kinect2 live: cannot open the Kinect V2 '" + s + "'", "check the serial and USB permissions (udev rules of libfreenect2)");
    device_->setColorFrameListener(&listener_);
    device_->setIrAndDepthFrameListener(&listener_);
    if (!device_->start()) throw RuntimeError("kinect2 live: the device did not start");
    const auto ir = device_->getIrCameraParams();
    registration_ = std::make_unique<libfreenect2::Registration>(ir, device_->getColorCameraParams());
    K_.fx = ir.fx, K_.fy = ir.fy, K_.cx = ir.cx, K_.cy = ir.cy;
    K_.width = 512, K_.height = 424, K_.min_depth = 0.5, K_.max_depth = 4.5;
  }
  ~Freenect2Live() override {
    if (device_) {
      device_->stop();
      device_->close();
    }
  }

  std::optional<Frame> grab() override {
    libfreenect2::FrameMap frames;
    if (!listener_.waitForNewFrame(frames, 10 * 1000)) throw RuntimeError("kinect2 live: no frame within 10 s");
    libfreenect2::Frame* rgb = frames[libfreenect2::Frame::Color];
    libfreenect2::Frame* depth = frames[libfreenect2::Frame::Depth];
    libfreenect2::Frame undistorted(512, 424, 4), registered(512, 424, 4);
    registration_->apply(rgb, depth, &undistorted, &registered);
    auto cloud = std::make_shared<Cloud>(512u, 424u);
    cloud->is_dense = false;
    constexpr float nan = std::numeric_limits<float>::quiet_NaN();
    const auto* d = reinterpret_cast<const float*>(undistorted.data);
    const auto* c = reinterpret_cast<const uint32_t*>(registered.data);
    for (int v = 0; v < 424; ++v)
      for (int u = 0; u < 512; ++u) {
        const size_t i = static_cast<size_t>(v) * 512 + u;
        Point& p = (*cloud)[i];
        p.normal_x = p.normal_y = p.normal_z = p.curvature = nan;
        const float z = d[i] / 1000.0f;  // libfreenect2 depth is in millimetres
        if (!(z >= K_.min_depth && z <= K_.max_depth)) {
          p.x = p.y = p.z = nan;
          p.r = p.g = p.b = 0;
          continue;
        }
        p.x = static_cast<float>((u - K_.cx) * z / K_.fx);
        p.y = static_cast<float>((v - K_.cy) * z / K_.fy);
        p.z = z;
        const uint32_t bgrx = c[i];
        p.b = bgrx & 0xff, p.g = (bgrx >> 8) & 0xff, p.r = (bgrx >> 16) & 0xff, p.a = 255;
      }
    listener_.release(frames);
    Frame f;
    f.id = "live-" + std::to_string(count_++);
    f.cloud = cloud;
    f.intrinsics = K_;
    f.timestamp = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    return f;
  }

 private:
  libfreenect2::Freenect2 ctx_;
  libfreenect2::Freenect2Device* device_ = nullptr;
  libfreenect2::SyncMultiFrameListener listener_;
  std::unique_ptr<libfreenect2::Registration> registration_;
  CameraIntrinsics K_;
  size_t count_ = 0;
};

}  // namespace

std::unique_ptr<Live> open_live(const std::string& serial) { return std::make_unique<Freenect2Live>(serial); }

#else

std::unique_ptr<Live> open_live(const std::string&) {
  throw InputError("kinect2: mode live is not available: reglab was built without libfreenect2",
                   "install libfreenect2 (https://github.com/OpenKinect/libfreenect2, `cmake -DBUILD_OPENNI2_DRIVER=OFF`, "
                   "make install), then reconfigure reglab with -DREGLAB_WITH_FREENECT2=ON "
                   "(-Dfreenect2_DIR=<prefix>/lib/cmake/freenect2) and rebuild; or use mode simulate / replay");
}

#endif

}  // namespace reglab::kinect2
