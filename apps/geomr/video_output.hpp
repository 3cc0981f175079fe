#pragma once
// The MP4 videos of `geomr render --video`, `geomr demo` and `geomr live` (docs/design.md
// section 1, "Outputs"): written under the partial name of core/atomic_file.hpp and renamed
// when complete, so an interrupted or failed run never leaves a video that looks finished.

#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>
#include <opencv2/videoio.hpp>

namespace geomr::cli {

/// An MP4 file of RGB frames at a fixed rate, opened at the first frame (its size is the
/// video's). Until finish() the frames go to partialPath(path) (`name.<pid>.partial.mp4`:
/// OpenCV picks the container from the last extension); a writer destroyed without finish()
/// removes it.
class Mp4Writer {
 public:
  Mp4Writer(std::string path, double fps);
  ~Mp4Writer();
  Mp4Writer(const Mp4Writer&) = delete;
  Mp4Writer& operator=(const Mp4Writer&) = delete;

  /// Appends `imageRgb` (CV_8UC3 RGB, the size of the first frame) `repeat` times. Throws
  /// EnvironmentError when OpenCV's FFmpeg backend has neither H.264 nor MPEG-4.
  void write(const cv::Mat& imageRgb, std::size_t repeat = 1);
  /// Closes the video and renames it to its path; nothing when no frame was written. Throws
  /// InputError when the rename fails.
  void finish();

  const std::string& path() const { return mPath; }
  bool empty() const { return !mVideo; }

 private:
  std::string mPath, mPartial;
  double mFps;
  std::optional<cv::VideoWriter> mVideo;
  cv::Mat mBgr;
};

}  // namespace geomr::cli
