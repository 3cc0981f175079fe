#include "video_output.hpp"

#include <filesystem>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "geomr/core/atomic_file.hpp"
#include "geomr/core/error.hpp"

namespace geomr::cli {

Mp4Writer::Mp4Writer(std::string path, double fps)
    : mPath(std::move(path)), mPartial(partialPath(mPath)), mFps(fps) {}

Mp4Writer::~Mp4Writer() {
  if (!mVideo) return;
  // Reached without finish() only while an exception unwinds: keep no partial file behind.
  mVideo->release();
  std::error_code ec;
  std::filesystem::remove(mPartial, ec);
}

void Mp4Writer::write(const cv::Mat& imageRgb, std::size_t repeat) {
  if (!mVideo) {
    mVideo.emplace();
    for (const char* codec : {"avc1", "mp4v"}) {
      const int fourcc = cv::VideoWriter::fourcc(codec[0], codec[1], codec[2], codec[3]);
      if (mVideo->open(mPartial, fourcc, mFps, imageRgb.size())) break;
    }
    if (!mVideo->isOpened()) {
      mVideo.reset();
      throw EnvironmentError("cannot write the video '" + mPath +
                             "' (OpenCV's FFmpeg backend has neither H.264 nor MPEG-4)");
    }
  }
  cv::cvtColor(imageRgb, mBgr, cv::COLOR_RGB2BGR);
  for (std::size_t i = 0; i < repeat; ++i) mVideo->write(mBgr);
}

void Mp4Writer::finish() {
  if (!mVideo) return;
  mVideo->release();
  mVideo.reset();
  commitPartial(mPartial, mPath);
}

}  // namespace geomr::cli
