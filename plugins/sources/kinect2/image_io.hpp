#pragma once
// PNG through libpng (16-bit depth, 8-bit colour) and JPEG colour through libjpeg.
#include <cstdint>
#include <string>
#include <vector>

namespace reglab::kinect2 {

struct DepthImage {
  int width = 0, height = 0;
  std::vector<uint16_t> data;  // row-major, 0 = no measurement
};
struct ColourImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes a pixel
};

// Throws InputError naming the file when it is not a 16-bit single-channel PNG.
DepthImage read_depth_png(const std::string& path);
// Any 8-bit PNG (grey, grey+alpha, RGB, RGBA, palette) as RGB.
ColourImage read_colour_png(const std::string& path);
// A colour image by extension: .png (libpng) or .jpg/.jpeg (libjpeg); InputError
// naming the file when it cannot be decoded.
ColourImage read_colour_image(const std::string& path);
// Throw RuntimeError when the file cannot be written.
void write_depth_png(const std::string& path, const DepthImage& image);
void write_colour_png(const std::string& path, const ColourImage& image);

}  // namespace reglab::kinect2
