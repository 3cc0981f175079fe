#include <cmath>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "source_detail.hpp"

namespace geomr::detail {

cv::Mat decodeDepth(const cv::Mat& raw, DepthEncoding encoding, double depthScale) {
  cv::Mat metres(raw.size(), CV_32FC1);
  switch (encoding) {
    case DepthEncoding::Linear:
      raw.convertTo(metres, CV_32F, 1.0 / depthScale);
      break;
    case DepthEncoding::LinearNo65535:
      raw.convertTo(metres, CV_32F, 1.0 / depthScale);
      metres.setTo(0.0f, raw == 65535);
      break;
    case DepthEncoding::NyuDisparity: {
      // Kinect v1 disparities have 11 bits. NYU's raw PGMs are stored little-endian although PGM
      // is big-endian, so read per the PGM spec they exceed 2047: swap the bytes back then.
      double maxValue = 0.0;
      cv::minMaxLoc(raw, nullptr, &maxValue);
      const bool swapped = maxValue > 2047.0;
      // NYU Depth v2 toolbox: 2047 means no measurement; depth is clipped to (0, 10] m.
      raw.forEach<uint16_t>([&](uint16_t v, const int* pos) {
        const uint16_t d = swapped ? static_cast<uint16_t>((v >> 8) | (v << 8)) : v;
        const float z = (d >= 2047) ? 0.0f : static_cast<float>(351.3 / (1092.5 - d));
        metres.at<float>(pos[0], pos[1]) = (std::isfinite(z) && z > 0.0f && z <= 10.0f) ? z : 0.0f;
      });
      break;
    }
    case DepthEncoding::SunRotated:
      raw.forEach<uint16_t>([&](uint16_t v, const int* pos) {
        const uint16_t mm = static_cast<uint16_t>(((v >> 3) | (v << 13)) & 0xFFFF);
        metres.at<float>(pos[0], pos[1]) = static_cast<float>(mm / depthScale);
      });
      break;
  }
  return metres;
}

FileListSource::FileListSource(SourceInfo info, std::vector<FileFrame> frames,
                               DepthEncoding encoding)
    : FrameSource(std::move(info)), mFrames(std::move(frames)), mEncoding(encoding) {
  mInfo.frameCount = mFrames.size();
  mInfo.randomAccess = true;
}

std::optional<RgbdFrame> FileListSource::decode(std::size_t index) {
  const FileFrame& files = mFrames.at(index);
  RgbdFrame frame;
  frame.index = index;
  frame.timestamp = files.timestamp;
  try {
    frame.color = readColorImage(files.color);
    if (!files.depth.empty()) {
      const cv::Mat raw = readDepthImage16(files.depth);
      requireSize(raw, mInfo.depth.width, mInfo.depth.height, index, files.depth, "depth image");
      frame.depth = decodeDepth(raw, mEncoding, mInfo.depthScale);
    }
  } catch (const FrameError&) {
    throw;
  } catch (const InputError& e) {
    throw FrameError(index, e.what());
  }
  requireSize(frame.color, mInfo.color.width, mInfo.color.height, index, files.color,
              "colour image");
  frame.cameraToWorld = files.pose;
  if (!files.poseFile.empty()) {
    try {
      frame.cameraToWorld = RigidTransform::fromMatrix(readMatrix4(files.poseFile, "pose file"),
                                                       "pose file '" + files.poseFile + "'");
    } catch (const InputError& e) {
      throw FrameError(index, e.what());
    }
  }
  return frame;
}

}  // namespace geomr::detail
