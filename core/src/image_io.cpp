#include "geomr/core/image_io.hpp"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string_view>
#include <vector>

#include <turbojpeg.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/atomic_file.hpp"
#include "geomr/core/error.hpp"

namespace geomr {
namespace fs = std::filesystem;

namespace {

void requireFile(const std::string& path, const char* what) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError(std::string(what) + " '" + path + "' does not exist or is not a file");
  }
}

/// The bytes of an encoded image. libjpeg decodes a truncated JPEG into a partly grey image with
/// only a warning on stderr, so JPEG and PNG files are checked for their end marker here and a
/// truncated file is an error before any decoder sees it.
std::vector<uchar> readEncodedImage(const std::string& path, const char* what) {
  requireFile(path, what);
  std::ifstream in(path, std::ios::binary);
  std::vector<uchar> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof())
    throw InputError(std::string(what) + " '" + path + "' cannot be read");
  if (bytes.empty()) throw InputError(std::string(what) + " '" + path + "' is empty (0 bytes)");
  auto tailHas = [&](std::initializer_list<uchar> marker) {
    const std::size_t window = std::min<std::size_t>(bytes.size(), 64);
    return std::search(bytes.end() - window, bytes.end(), marker.begin(), marker.end()) !=
           bytes.end();
  };
  const bool jpeg = bytes.size() >= 2 && bytes[0] == 0xFF && bytes[1] == 0xD8;
  const bool png = bytes.size() >= 8 && bytes[0] == 0x89 && bytes[1] == 'P' && bytes[2] == 'N';
  if ((jpeg && !tailHas({0xFF, 0xD9})) || (png && !tailHas({'I', 'E', 'N', 'D'}))) {
    throw InputError(std::string(what) + " '" + path + "' is truncated (no " +
                     (jpeg ? "JPEG EOI" : "PNG IEND") + " marker at its end)");
  }
  return bytes;
}

/// The image decoded from `bytes`, the contents of `path` (imdecode `flags`). OpenCV throws for a
/// header above its size limits (2^30 pixels, sides of 2^20) and for a decoder's internal errors:
/// InputErrors naming the file here, as is a file no decoder reads.
cv::Mat decodeImage(const std::vector<uchar>& bytes, const std::string& path, const char* what,
                    int flags) {
  cv::Mat image;
  try {
    image = cv::imdecode(bytes, flags);
  } catch (const cv::Exception& e) {
    throw InputError(std::string(what) + " '" + path + "' cannot be decoded (OpenCV: " + e.err +
                     ")");
  }
  if (image.empty()) {
    throw InputError(std::string(what) + " '" + path +
                     "' cannot be decoded (unreadable or truncated)");
  }
  return image;
}

bool isJpeg(const std::vector<uchar>& bytes) {
  return bytes.size() >= 3 && bytes[0] == 0xFF && bytes[1] == 0xD8 && bytes[2] == 0xFF;
}

/// A JPEG decoded by TurboJPEG into CV_8UC3 RGB. libjpeg recovers from corrupt data (a bad
/// Huffman code, a missing marker, data past the end) with a *warning* and a partly garbage
/// image; OpenCV only prints it. Here a warning stops decoding and is an InputError, so that a
/// corrupt frame is a bad frame (skippable with --skip-bad-frames), never silent garbage.
cv::Mat decodeJpegRgb(const std::vector<uchar>& bytes, const std::string& path, const char* what) {
  const std::unique_ptr<void, int (*)(tjhandle)> tj(tjInitDecompress(), tjDestroy);
  if (!tj)
    throw EnvironmentError(std::string("TurboJPEG cannot start: ") + tjGetErrorStr2(nullptr));
  const std::string name = std::string(what) + " '" + path + "'";
  int width = 0, height = 0, subsampling = 0, colorspace = 0;
  if (tjDecompressHeader3(tj.get(), bytes.data(), bytes.size(), &width, &height, &subsampling,
                          &colorspace) != 0) {
    throw InputError(name + " cannot be decoded (JPEG: " + tjGetErrorStr2(tj.get()) + ")");
  }
  constexpr int kMaxSide = 16384;  // as CameraIntrinsics::validate: no camera has more
  if (width < 1 || height < 1 || width > kMaxSide || height > kMaxSide) {
    throw InputError(name + " is " + std::to_string(width) + " x " + std::to_string(height) +
                     " px; expected at most " + std::to_string(kMaxSide) + " px a side");
  }
  cv::Mat rgb(height, width, CV_8UC3);
  if (tjDecompress2(tj.get(), bytes.data(), bytes.size(), rgb.data, width,
                    static_cast<int>(rgb.step), height, TJPF_RGB, TJFLAG_STOPONWARNING) != 0) {
    const bool warning = tjGetErrorCode(tj.get()) == TJERR_WARNING;
    throw InputError(
        name + (warning ? " is corrupt (JPEG decoder warning: " : " cannot be decoded (JPEG: ") +
        tjGetErrorStr2(tj.get()) + ")");
  }
  return rgb;
}

}  // namespace

cv::Mat readColorImage(const std::string& path) {
  const std::vector<uchar> bytes = readEncodedImage(path, "colour image");
  if (isJpeg(bytes)) return decodeJpegRgb(bytes, path, "colour image");
  const cv::Mat bgr = decodeImage(bytes, path, "colour image", cv::IMREAD_COLOR);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

cv::Mat readDepthImage16(const std::string& path) {
  cv::Mat raw =
      decodeImage(readEncodedImage(path, "depth image"), path, "depth image", cv::IMREAD_UNCHANGED);
  if (raw.type() != CV_16UC1) {
    throw InputError("depth image '" + path + "' is " + cv::typeToString(raw.type()) +
                     "; expected one 16-bit channel (CV_16UC1)");
  }
  return raw;
}

cv::Mat readFloatImage(const std::string& path) {
  // OpenCV reads EXR only when this is set before its first EXR read (docs/design.md section 1).
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  cv::Mat raw =
      decodeImage(readEncodedImage(path, "float image"), path, "float image", cv::IMREAD_UNCHANGED);
  if (raw.depth() != CV_32F || (raw.channels() != 1 && raw.channels() != 3)) {
    throw InputError("float image '" + path + "' is " + cv::typeToString(raw.type()) +
                     "; expected CV_32FC1 or CV_32FC3");
  }
  if (raw.channels() == 3) cv::cvtColor(raw, raw, cv::COLOR_BGR2RGB);
  return raw;
}

void writeImageAtomic(const std::string& path, const cv::Mat& image, bool rgb) {
  if (image.empty()) throw PreconditionError("writeImageAtomic: empty image for '" + path + "'");
  cv::Mat out = image;
  if (rgb && image.channels() == 3) cv::cvtColor(image, out, cv::COLOR_RGB2BGR);
  // Encoded in memory, so that every byte reaches the file through writeFileAtomic()'s checked
  // writes (OpenCV's file encoders do not all report a full disk).
  std::vector<uchar> encoded;
  bool ok = false;
  try {
    ok = cv::imencode(fs::path(path).extension().string(), out, encoded);
  } catch (const cv::Exception& e) {
    throw InputError("cannot write image '" + path + "': " + e.err);
  }
  if (!ok) throw InputError("cannot write image '" + path + "': OpenCV cannot encode it");
  writeFileAtomic(path,
                  std::string_view(reinterpret_cast<const char*>(encoded.data()), encoded.size()));
}

void writeTextAtomic(const std::string& path, const std::string& text) {
  writeFileAtomic(path, text);
}

}  // namespace geomr
