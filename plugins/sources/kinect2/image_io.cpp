#include "image_io.hpp"

#include <png.h>
// libjpeg needs FILE and size_t declared first
#include <cstdio>
#include <jpeglib.h>

#include <csetjmp>
#include <cctype>
#include <cstring>
#include <cstdio>
#include <memory>

#include "reglab/errors.hpp"
#include "reglab/input_output.hpp"

namespace reglab::kinect2 {

namespace {

struct File {
  std::FILE* f = nullptr;
  ~File() {
    if (f) std::fclose(f);
  }
};

void on_warning(png_structp, png_const_charp) {}  // libpng warnings are not ours to print
// libpng's default prints "libpng error: ..." on stderr: keep the text for our message
[[noreturn]] void on_error(png_structp png, png_const_charp message) {
  if (auto* text = static_cast<std::string*>(png_get_error_ptr(png))) *text = message;
  png_longjmp(png, 1);
}

struct Raw {
  int width = 0, height = 0, bit_depth = 0, colour_type = 0, channels = 0;
  std::vector<uint8_t> bytes;
  std::string error, fix;  // fix: when the caller's generic one does not fit
};

// A header may declare up to 2^31 x 2^31 pixels (PNG) or 65500 x 65500 (JPEG);
// decoding allocates for them before it finds the data missing. The message
// for a size over the limit, or empty when it is within.
std::string image_size_problem(const char* format, unsigned long long width, unsigned long long height,
                               int bytes_per_pixel) {
  const unsigned long long limit = input_limits().max_image_pixels;
  if (width > 0 && height > 0 && width * height <= limit) return {};
  char gb[32];
  std::snprintf(gb, sizeof gb, "%.3g", static_cast<double>(width * height) * bytes_per_pixel / 1e9);
  return std::string("the ") + format + " header declares " + std::to_string(width) + " x " + std::to_string(height) +
         " pixels (" + gb + " GB decoded), over the limit of " + std::to_string(limit) + " pixels";
}
const char* const kImageSizeFix =
    "the file is corrupt or not a camera frame (Kinect V2 depth is 512 x 424, colour 1920 x 1080); re-copy it "
    "(raise REGLAB_MAX_IMAGE_PIXELS if it really is this large)";

// Reads the file as stored (after expanding palettes and low bit depths when
// `expand`), so the caller can check the bit depth the file really has.
bool read_raw(const std::string& path, bool expand, Raw& out) {
  File file;
  file.f = std::fopen(path.c_str(), "rb");
  if (!file.f) {
    out.error = "cannot open the PNG file";
    return false;
  }
  png_byte sig[8];
  if (std::fread(sig, 1, 8, file.f) != 8 || png_sig_cmp(sig, 0, 8) != 0) {
    out.error = "not a PNG file";
    return false;
  }
  std::string libpng_message;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &libpng_message, on_error, on_warning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_read_struct(&png, &info, nullptr);
    out.error = "libpng could not start";
    return false;
  }
  std::vector<png_bytep> rows;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    out.error = "the PNG file is corrupt or truncated" + (libpng_message.empty() ? "" : " (" + libpng_message + ")");
    return false;
  }
  png_init_io(png, file.f);
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  out.bit_depth = png_get_bit_depth(png, info);
  out.colour_type = png_get_color_type(png, info);
  const std::string too_large = image_size_problem("PNG", png_get_image_width(png, info),
                                                   png_get_image_height(png, info), out.bit_depth == 16 ? 2 : 1);
  if (!too_large.empty()) {
    png_destroy_read_struct(&png, &info, nullptr);
    out.error = too_large;
    out.fix = kImageSizeFix;
    return false;
  }
  out.width = static_cast<int>(png_get_image_width(png, info));
  out.height = static_cast<int>(png_get_image_height(png, info));
  if (expand) {
    if (out.colour_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
    if (out.bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
    if (out.bit_depth == 16) png_set_strip_16(png);
  } else if (out.bit_depth == 16) {
    png_set_swap(png);  // PNG stores 16-bit samples big-endian
  }
  png_read_update_info(png, info);
  out.channels = png_get_channels(png, info);
  const size_t stride = png_get_rowbytes(png, info);
  out.bytes.assign(stride * static_cast<size_t>(out.height), 0);
  rows.resize(static_cast<size_t>(out.height));
  for (int r = 0; r < out.height; ++r) rows[static_cast<size_t>(r)] = out.bytes.data() + stride * static_cast<size_t>(r);
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

void write_png(const std::string& path, int width, int height, int bit_depth, int colour_type, const uint8_t* data,
               size_t stride) {
  File file;
  file.f = std::fopen(path.c_str(), "wb");
  if (!file.f) throw RuntimeError("cannot write " + path);
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, on_warning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    throw RuntimeError("libpng could not start writing " + path);
  }
  std::vector<png_bytep> rows(static_cast<size_t>(height));
  for (int r = 0; r < height; ++r) rows[static_cast<size_t>(r)] = const_cast<png_bytep>(data + stride * static_cast<size_t>(r));
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw RuntimeError("libpng failed writing " + path);
  }
  png_init_io(png, file.f);
  png_set_compression_level(png, 1);  // speed over size: frames are written as they are simulated
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), bit_depth, colour_type,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (bit_depth == 16) png_set_swap(png);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
}

}  // namespace

DepthImage read_depth_png(const std::string& path) {
  Raw raw;
  if (!read_raw(path, false, raw))
    throw InputError(raw.error, raw.fix.empty() ? "give a 16-bit single-channel depth PNG" : raw.fix, {path});
  if (raw.bit_depth != 16 || raw.colour_type != PNG_COLOR_TYPE_GRAY)
    throw InputError("the depth image is " + std::to_string(raw.bit_depth) + "-bit with " +
                         std::to_string(raw.channels) + " channel(s), not 16-bit single-channel",
                     "depth PNGs must be 16-bit greyscale (TUM: depth x 5000, Redwood: millimetres)", {path});
  DepthImage d;
  d.width = raw.width;
  d.height = raw.height;
  d.data.resize(static_cast<size_t>(raw.width) * raw.height);
  std::memcpy(d.data.data(), raw.bytes.data(), d.data.size() * 2);
  return d;
}

ColourImage read_colour_png(const std::string& path) {
  Raw raw;
  if (!read_raw(path, true, raw))
    throw InputError(raw.error, raw.fix.empty() ? "give an 8-bit PNG colour image" : raw.fix, {path});
  ColourImage c;
  c.width = raw.width;
  c.height = raw.height;
  c.rgb.resize(static_cast<size_t>(raw.width) * raw.height * 3);
  const size_t n = static_cast<size_t>(raw.width) * raw.height;
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* s = raw.bytes.data() + i * static_cast<size_t>(raw.channels);
    const bool grey = raw.channels <= 2;
    c.rgb[3 * i] = s[0];
    c.rgb[3 * i + 1] = grey ? s[0] : s[1];
    c.rgb[3 * i + 2] = grey ? s[0] : s[2];
  }
  return c;
}

namespace {
// libjpeg reports fatal errors through error_exit, which must not return: jump
// back and turn it into an InputError instead of letting it exit the process.
struct JpegError {
  jpeg_error_mgr mgr;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};
void jpeg_error_exit(j_common_ptr info) {
  auto* e = reinterpret_cast<JpegError*>(info->err);
  (*info->err->format_message)(info, e->message);
  std::longjmp(e->jump, 1);
}
void jpeg_quiet(j_common_ptr, int) {}
}  // namespace

static ColourImage read_colour_jpeg(const std::string& path) {
  std::unique_ptr<FILE, int (*)(FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!file) throw InputError("cannot open the colour image", "check the path and permissions", {path});
  jpeg_decompress_struct info{};
  JpegError err{};
  info.err = jpeg_std_error(&err.mgr);
  err.mgr.error_exit = jpeg_error_exit;
  err.mgr.emit_message = jpeg_quiet;
  ColourImage c;
  if (setjmp(err.jump)) {
    jpeg_destroy_decompress(&info);
    throw InputError(std::string("not a readable JPEG image (") + err.message + ")",
                     "give a complete 8-bit JPEG or PNG colour image", {path});
  }
  jpeg_create_decompress(&info);
  jpeg_stdio_src(&info, file.get());
  jpeg_read_header(&info, TRUE);
  if (const std::string too_large = image_size_problem("JPEG", info.image_width, info.image_height, 3);
      !too_large.empty()) {
    jpeg_destroy_decompress(&info);
    throw InputError(too_large, kImageSizeFix, {path});
  }
  info.out_color_space = JCS_RGB;
  jpeg_start_decompress(&info);
  c.width = static_cast<int>(info.output_width);
  c.height = static_cast<int>(info.output_height);
  c.rgb.resize(static_cast<size_t>(c.width) * c.height * 3);
  while (info.output_scanline < info.output_height) {
    JSAMPROW row = c.rgb.data() + static_cast<size_t>(info.output_scanline) * c.width * 3;
    jpeg_read_scanlines(&info, &row, 1);
  }
  jpeg_finish_decompress(&info);
  jpeg_destroy_decompress(&info);
  return c;
}

ColourImage read_colour_image(const std::string& path) {
  std::string ext = path.substr(path.find_last_of('.') == std::string::npos ? path.size() : path.find_last_of('.'));
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (ext == ".jpg" || ext == ".jpeg") return read_colour_jpeg(path);
  return read_colour_png(path);
}

void write_depth_png(const std::string& path, const DepthImage& image) {
  write_png(path, image.width, image.height, 16, PNG_COLOR_TYPE_GRAY,
            reinterpret_cast<const uint8_t*>(image.data.data()), static_cast<size_t>(image.width) * 2);
}

void write_colour_png(const std::string& path, const ColourImage& image) {
  write_png(path, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, image.rgb.data(),
            static_cast<size_t>(image.width) * 3);
}

}  // namespace reglab::kinect2
