#pragma once
// Private helpers shared by the frame sources.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/sources/frame_source.hpp"

namespace geomr::detail {

/// Whitespace-separated numbers of one text file, line by line (blank and '#' lines dropped).
struct NumberLine {
  int lineNumber;  ///< 1-based, for error messages
  std::vector<double> values;
};
/// Throws InputError "file:line: ..." on a token that is not a number.
std::vector<NumberLine> readNumberLines(const std::string& path, const std::string& what);

/// Calls `visit(line, lineNumber)` for each line of a text file that is neither blank nor a '#'
/// comment. Throws InputError naming `what` when the file cannot be opened.
void forEachDataLine(const std::string& path, const std::string& what,
                     const std::function<void(const std::string&, int)>& visit);

Eigen::Matrix4d readMatrix4(const std::string& path, const std::string& what);

/// Throws FrameError unless `image` is `width` x `height`.
void requireSize(const cv::Mat& image, int width, int height, std::size_t index,
                 const std::string& path, const char* what);

std::unique_ptr<FrameSource> makeSevenScenesSource(const std::string& folder, bool colorOnly);
std::unique_ptr<FrameSource> makeTumSource(const std::string& folder);
std::unique_ptr<FrameSource> makeRedwoodSource(const std::string& folder);
enum class SingleFrameKind { Tum, Nyu, Sun };
std::unique_ptr<FrameSource> makeSingleFrameSource(const std::string& colorPath,
                                                   const std::string& depthPath,
                                                   SingleFrameKind kind);
/// `path` is a .oni file; `uri` empty for the first live device. One of the two is set.
std::unique_ptr<FrameSource> makeOpenNI2Source(const std::string& path, const std::string& uri);

}  // namespace geomr::detail

namespace geomr::detail {

/// How a 16-bit depth image encodes depth.
enum class DepthEncoding {
  Linear,         ///< metres = value / depthScale, 0 invalid
  LinearNo65535,  ///< as Linear, and 65535 invalid too (7-Scenes)
  NyuDisparity,   ///< Kinect v1 raw disparity: metres = 351.3 / (1092.5 - d), 2047 invalid
  SunRotated,     ///< SUN RGB-D: mm = (v >> 3 | v << 13) & 0xFFFF, 0 invalid
};

/// Decodes a stored depth image to metres (CV_32FC1, 0 invalid).
cv::Mat decodeDepth(const cv::Mat& raw16, DepthEncoding encoding, double depthScale);

/// The files of one frame of a folder-based source.
struct FileFrame {
  std::string color;     ///< colour image path
  std::string depth;     ///< depth image path, empty for colour-only sources
  std::string poseFile;  ///< 4 x 4 camera-to-world text file, read when the frame is decoded
  std::optional<RigidTransform> pose;  ///< pose known up front (TUM, Redwood)
  double timestamp = 0.0;
};

/// A random-access source over a list of per-frame files (7-Scenes, TUM, Redwood, single frames).
class FileListSource : public FrameSource {
 public:
  FileListSource(SourceInfo info, std::vector<FileFrame> frames, DepthEncoding encoding);

 protected:
  std::optional<RgbdFrame> decode(std::size_t index) override;

 private:
  std::vector<FileFrame> mFrames;
  DepthEncoding mEncoding;
};

}  // namespace geomr::detail
