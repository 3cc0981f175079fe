// Single RGB-D frames in the formats Open3D reads (TUM, NYU Depth v2 raw, SUN RGB-D).

#include <Eigen/Core>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "source_detail.hpp"

namespace geomr::detail {

namespace {

/// PrimeSense / TUM defaults (Open3D uses these for TUM and SUN frames).
CameraIntrinsics primeSenseDefault(int width, int height) {
  return CameraIntrinsics::fromFocal(width, height, 525.0, 525.0, 319.5, 239.5);
}

/// NYU Depth v2 toolbox calibration (camera_params.m) of the Kinect v1 it was recorded with.
void setNyuCalibration(SourceInfo& info, int width, int height) {
  info.color = CameraIntrinsics::fromFocal(width, height, 518.8579, 519.4696, 325.5824, 253.7362);
  info.color.distortion = {0.20797, -0.58614, 0.00072231, 0.00104796, 0.49857};
  info.depth = CameraIntrinsics::fromFocal(width, height, 582.6245, 582.6910, 313.0448, 238.4439);
  info.depth.distortion = {-0.099897, 0.390653, 0.0019291, -0.0019422, -0.510317};
  // The toolbox stores R = -M and maps p -> R p + [t_x; t_z; t_y]; the projection cancels the
  // sign of the whole point, so the effective transform is M p - [t_x; t_z; t_y]. Checked by edge
  // alignment on the bundled frame (tests/conditioning/test_depth_mapping.cpp): mean distance
  // from depth edges to colour edges 4.95 px unmapped, 1.99 px with this transform, 3.04 px with
  // the translation's sign flipped, 2.68 / 3.60 px with M transposed.
  Eigen::Matrix3d r;
  r << 0.999978, -0.005036, -0.004320, 0.005052, 0.999981, 0.003666, 0.004301, -0.003688, 0.999984;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = Eigen::Vector3d(-0.025032, 0.00029342, -0.00066239);
  info.depthToColor = RigidTransform::fromMatrix(m, "NYU calibration", 1e-3);
}

}  // namespace

std::unique_ptr<FrameSource> makeSingleFrameSource(const std::string& colorPath,
                                                   const std::string& depthPath,
                                                   SingleFrameKind kind) {
  const cv::Mat color = readColorImage(colorPath);
  const cv::Mat depth = readDepthImage16(depthPath);
  SourceInfo info;
  info.location = depthPath;
  DepthEncoding encoding = DepthEncoding::Linear;
  switch (kind) {
    case SingleFrameKind::Tum:
      info.format = "tum-frame";
      info.depthScale = 5000.0;
      info.color = info.depth = primeSenseDefault(color.cols, color.rows);
      break;
    case SingleFrameKind::Sun:
      info.format = "sun-frame";
      info.depthScale = 1000.0;
      info.color = info.depth = primeSenseDefault(color.cols, color.rows);
      encoding = DepthEncoding::SunRotated;
      break;
    case SingleFrameKind::Nyu:
      info.format = "nyu-frame";
      info.depthScale = 0.0;  // raw disparity, not linear in depth
      setNyuCalibration(info, color.cols, color.rows);
      encoding = DepthEncoding::NyuDisparity;
      break;
  }
  info.depth.width = depth.cols;
  info.depth.height = depth.rows;
  // A single frame defines the world: its camera-to-world pose is the identity (the convention of
  // KinectFusion's first frame), so fusion and stitching accept it like any posed source.
  info.hasPoses = true;
  FileFrame frame;
  frame.color = colorPath;
  frame.depth = depthPath;
  frame.pose = RigidTransform();
  return std::make_unique<FileListSource>(std::move(info), std::vector<FileFrame>{frame}, encoding);
}

}  // namespace geomr::detail
