// The differential G-Buffer against analytic geometry: occlusion of a sphere by real depth,
// real-surface materials (docs/design.md section 6, thesis Eq. 3.1 / 3.2), normal encoding,
// heightfield manipulation; and the GL plumbing under it (gl/): the context, texture transfers
// and the cube-face projections of layered rendering against the OpenGL specification.

#include <array>
#include <cmath>
#include <utility>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/gbuffer/gbuffer.hpp"
#include "geomr/gbuffer/manipulation.hpp"
#include "geomr/gl/cube_faces.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/gl/texture_io.hpp"
#include "geomr/mesh/mesh.hpp"
#include "render_test_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

using test::glContext;
using test::pixelRay;
using test::raySphere;

constexpr double kDeg = M_PI / 180.0;

double angleDeg(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return std::acos(std::clamp<double>(a.normalized().dot(b.normalized()), -1.0, 1.0)) / kDeg;
}

TEST(GlContext, OpenGl45Core) {
  GlContext& c = glContext();
  EXPECT_FALSE(c.renderer().empty());
  EXPECT_NE(c.version().find("4.5"), std::string::npos) << c.version();
  EXPECT_FALSE(c.platform().empty());
}

// gl/'s cv::Mat <-> texture transfers and layered cube-map rendering, headless.

TEST(GlTextures, ImagesAndCubeFacesComeBackUnchanged) {
  glContext().makeCurrent();
  cv::Mat big(40, 50, CV_32FC3);
  cv::randu(big, cv::Scalar::all(-3.0), cv::Scalar::all(3.0));
  const cv::Mat view = big(cv::Rect(5, 7, 31, 17));  // not continuous: rows have a stride
  gl::Texture t = gl::makeTexture2D(GL_RGB32F, view.cols, view.rows);
  gl::uploadImage(t.id(), view);
  EXPECT_EQ(cv::norm(gl::readImage(t.id(), view.size(), CV_32FC3), view, cv::NORM_INF), 0.0);

  // Face f holds value f + (x + y N) / N^2 in every channel: any swap of faces, rows or columns
  // changes what comes back.
  constexpr int n = 8;
  std::array<cv::Mat, 6> faces;
  for (int f = 0; f < 6; ++f) {
    faces[f] = cv::Mat(n, n, CV_32FC4);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        faces[f].at<cv::Vec4f>(y, x) = cv::Vec4f::all(f + (x + y * n) / float(n * n));
  }
  gl::Texture cube = gl::makeTextureCube(GL_RGBA32F, n, 1, false);
  gl::uploadCubeFaces(cube.id(), 0, faces);
  std::array<cv::Mat, 6> back;
  gl::readCubeFaces(cube.id(), 0, n, CV_32FC4, back);
  for (int f = 0; f < 6; ++f) {
    EXPECT_EQ(cv::norm(back[f], faces[f], cv::NORM_INF), 0.0) << "face " << f;
  }
  glContext().checkErrors("texture round trip");

  std::array<cv::Mat, 6> mismatched = faces;
  mismatched[3] = cv::Mat(n, n, CV_32FC3);
  EXPECT_THROW(gl::uploadCubeFaces(cube.id(), 0, mismatched), PreconditionError);
}

/// The direction of face coordinates (s, t) of cube face f, OpenGL 4.6 table 8.19.
Eigen::Vector3f glCubeDirection(int face, float s, float t) {
  const float sc = 2 * s - 1, tc = 2 * t - 1;
  const Eigen::Vector3f d[6] = {{1, -tc, -sc}, {-1, -tc, sc}, {sc, 1, tc},
                                {sc, -1, -tc}, {sc, -tc, 1},  {-sc, -tc, -1}};
  return d[face];
}

TEST(GlTextures, CubeFaceViewProjectionsLookAlongTheFaceDirections) {
  // A point along the direction of face coordinates (s, t) lands at NDC (2s - 1, 2t - 1) of that
  // face (window y = 0 is row 0, t = 0), at GL's perspective depth of its distance along the axis.
  const float near = 0.1f, far = 10.0f;
  const auto m = gl::cubeFaceViewProjections(near, far);
  for (int f = 0; f < 6; ++f) {
    const Eigen::Map<const Eigen::Matrix4f> clipFromWorld(m[f].data());
    for (const auto& [s, t] : {std::pair{0.5f, 0.5f}, {0.1f, 0.8f}, {0.9f, 0.3f}}) {
      for (const float axis : {near, 1.0f, far}) {
        const Eigen::Vector4f clip =
            clipFromWorld * (axis * glCubeDirection(f, s, t)).homogeneous();
        const Eigen::Vector3f ndc = clip.head<3>() / clip.w();
        EXPECT_NEAR(ndc.x(), 2 * s - 1, 1e-5) << "face " << f;
        EXPECT_NEAR(ndc.y(), 2 * t - 1, 1e-5) << "face " << f;
        // GL's perspective depth: -1 at near, +1 at far.
        const float depth = ((far + near) - 2 * far * near / axis) / (far - near);
        EXPECT_NEAR(ndc.z(), depth, 1e-4) << "face " << f;
      }
    }
  }
}

TEST(NormalEncoding, OctahedralErrorBelowTenthOfADegree) {
  double worst = 0.0;
  for (int i = 0; i < 20000; ++i) {
    // Deterministic spiral over the sphere (Fibonacci lattice).
    const double z = 1.0 - 2.0 * (i + 0.5) / 20000.0, phi = i * M_PI * (3.0 - std::sqrt(5.0));
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3f n(static_cast<float>(r * std::cos(phi)),
                            static_cast<float>(r * std::sin(phi)), static_cast<float>(z));
    worst = std::max(worst, angleDeg(decodeNormal24(encodeNormal24(n)), n));
  }
  EXPECT_LT(worst, 0.1);  // docs/design.md section 6: 24 bits keep the error below 0.1 degree
}

TEST(Material, F0AndAlbedoFollowSpecEquations) {
  Material m;
  m.baseColor = {0.2f, 0.4f, 0.6f};
  m.reflectance = 0.5f;
  m.metalness = 0.25f;
  // f0 = 0.16 R^2 (1 - M) + C M ; A = C (1 - M)
  EXPECT_NEAR(m.f0().x(), 0.16 * 0.25 * 0.75 + 0.2 * 0.25, 1e-6);
  EXPECT_NEAR(m.f0().z(), 0.16 * 0.25 * 0.75 + 0.6 * 0.25, 1e-6);
  EXPECT_NEAR(m.diffuseAlbedo().y(), 0.4 * 0.75, 1e-6);
}

/// A 160 x 120 frame: a wall at z = 1.5 m and a "hand" (a box face) at z = 1.0 m in front of
/// the left half of the sphere of radius 0.25 m centred at (0, 0, 1.2) m.
struct OcclusionScene {
  CameraIntrinsics k = test::smallCamera();
  test::PlaneFrame real = test::planeFrame(k, {0, 0, -1}, -1.5);
  cv::Rect hand{40, 20, 35, 80};
  Eigen::Vector3d centre{0.0, 0.0, 1.2};
  double radius = 0.25;
  OcclusionScene() { real.depth(hand).setTo(1.0f); }
};

TEST(GBuffer, VirtualMaskMatchesAnalyticOcclusion) {
  OcclusionScene s;
  GBuffer gb(glContext(), s.k);
  gb.setRealSurfaces({s.real.depth, s.real.normals, s.real.color, {}}, {RealMaterial{}});
  Eigen::Matrix4f toCamera = Eigen::Matrix4f::Identity();
  toCamera.block<3, 1>(0, 3) = s.centre.cast<float>();
  auto sphere = std::make_shared<Mesh>(makeSphere(static_cast<float>(s.radius), 192, 96));
  gb.fill({{sphere, toCamera, Material{}}});
  const GBufferImages g = gb.download();

  cv::Mat expected = cv::Mat::zeros(s.k.height, s.k.width, CV_8UC1);
  cv::Mat hit = expected.clone();
  for (int v = 0; v < s.k.height; ++v) {
    for (int u = 0; u < s.k.width; ++u) {
      const Eigen::Vector3d d = pixelRay(s.k, u, v);
      const auto t = raySphere(Eigen::Vector3d::Zero(), d, s.centre, s.radius);
      if (!t) continue;
      hit.at<std::uint8_t>(v, u) = 255;
      const double zSphere = *t * d.z();
      // Coverage saturate((real - z) / 1 cm) of at least one half.
      if (s.real.depth.at<float>(v, u) - zSphere >= 0.005) expected.at<std::uint8_t>(v, u) = 255;
    }
  }
  cv::Mat realEdges = cv::Mat::zeros(expected.size(), CV_8UC1);
  realEdges(s.hand).setTo(255);
  const cv::Mat exclude = test::dilate(test::maskEdges(realEdges), 2) |
                          test::dilate(test::maskEdges(expected), 2) |
                          test::dilate(test::maskEdges(hit), 2);
  int checked = 0, wrong = 0, visible = 0;
  for (int v = 0; v < s.k.height; ++v) {
    for (int u = 0; u < s.k.width; ++u) {
      if (exclude.at<std::uint8_t>(v, u)) continue;
      const bool got = g.materialId.at<std::uint8_t>(v, u) >= kFirstVirtualMaterialId &&
                       g.coverage.at<float>(v, u) >= 0.5f;
      const bool want = expected.at<std::uint8_t>(v, u) != 0;
      ++checked;
      visible += want;
      if (got != want) ++wrong;
    }
  }
  EXPECT_GT(visible, 1000);                           // the sphere is mostly visible ...
  EXPECT_GT(cv::countNonZero(hit & ~expected), 300);  // ... and partly hidden by the hand
  EXPECT_EQ(wrong, 0) << "of " << checked << " pixels";
}

TEST(GBuffer, SoftEdgeRampsOverOneCentimetre) {
  // A virtual plane 5 mm in front of a real plane: coverage (real - virtual) / 1 cm = 0.5.
  const CameraIntrinsics k = test::smallCamera();
  const auto real = test::planeFrame(k, {0, 0, -1}, -1.0);
  GBuffer gb(glContext(), k);
  gb.setRealSurfaces({real.depth, real.normals, real.color, {}}, {RealMaterial{}});
  Eigen::Matrix4f t = Eigen::Matrix4f::Identity();
  // makePlane lies in x-z with normal -y: rotate it to face the camera (normal -z).
  t.topLeftCorner<3, 3>() =
      Eigen::AngleAxisf(static_cast<float>(-M_PI / 2), Eigen::Vector3f::UnitX()).toRotationMatrix();
  t(2, 3) = 0.995f;
  gb.fill({{std::make_shared<Mesh>(makePlane({0.4f, 0.4f})), t, Material{}}});
  const GBufferImages g = gb.download();
  EXPECT_NEAR(g.coverage.at<float>(60, 80), 0.5f, 1.5f / 255.0f);
  EXPECT_NEAR(g.depth.at<float>(60, 80), 0.995f, 1e-5f);
}

TEST(GBuffer, RealSurfacesCarryCameraAlbedoAndRegionMaterials) {
  const CameraIntrinsics k = test::smallCamera();
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, -0.93).normalized();
  auto real = test::planeFrame(k, n, -1.0, {200, 100, 50});
  cv::Mat regions = cv::Mat::zeros(k.height, k.width, CV_8UC1);
  regions(cv::Rect(0, 0, 80, 120)).setTo(1);
  RealMaterial plain;  // default: base colour 1, metalness 0, reflectance 0.5
  RealMaterial metal;
  metal.material.baseColor = {0.5f, 1.0f, 1.0f};
  metal.material.metalness = 1.0f;
  metal.material.roughness = 0.2f;
  GBuffer gb(glContext(), k);
  gb.setRealSurfaces({real.depth, real.normals, real.color, regions}, {plain, metal});
  gb.fill({});
  const GBufferImages g = gb.download();
  auto srgb = [](double c) {
    c /= 255.0;
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
  };
  double worstAngle = 0.0;
  for (int v = 0; v < k.height; v += 7) {
    for (int u = 0; u < k.width; u += 7) {
      ASSERT_GT(real.depth.at<float>(v, u), 0.0f);
      EXPECT_FLOAT_EQ(g.depth.at<float>(v, u), real.depth.at<float>(v, u));
      const cv::Vec3f rn = real.normals.at<cv::Vec3f>(v, u);
      const cv::Vec3f gn = g.normal.at<cv::Vec3f>(v, u);
      worstAngle = std::max(worstAngle, angleDeg({gn[0], gn[1], gn[2]}, {rn[0], rn[1], rn[2]}));
      const cv::Vec3b a = g.albedo.at<cv::Vec3b>(v, u), f = g.f0.at<cv::Vec3b>(v, u);
      if (u < 80) {  // metal, C = camera x (0.5, 1, 1): albedo 0, f0 = C
        EXPECT_EQ(g.materialId.at<std::uint8_t>(v, u), 2);
        EXPECT_NEAR(a[0], 0, 1);
        EXPECT_NEAR(f[0], 255.0 * 0.5 * srgb(200), 1.0);
        EXPECT_NEAR(f[1], 255.0 * srgb(100), 1.0);
        EXPECT_NEAR(g.roughness.at<float>(v, u), 0.2f, 0.5f / 255.0f);
      } else {  // dielectric: albedo = camera colour, f0 = 0.16 * 0.25 = 0.04
        EXPECT_EQ(g.materialId.at<std::uint8_t>(v, u), 1);
        EXPECT_NEAR(a[0], 255.0 * srgb(200), 1.0);
        EXPECT_NEAR(a[2], 255.0 * srgb(50), 1.0);
        EXPECT_NEAR(f[1], 255.0 * 0.04, 1.0);
      }
    }
  }
  EXPECT_LT(worstAngle, 0.1);
}

TEST(GBuffer, BumpReplacesDepthAndNormalsByTheHeightfield) {
  const CameraIntrinsics k = test::smallCamera();
  auto real = test::planeFrame(k, {0, 0, -1}, -1.2);
  Heightfield bump;
  bump.centre = {0.0f, 0.0f, 1.2f};
  bump.up = {0.0f, 0.0f, -1.0f};
  bump.radius = 0.3f;
  bump.height = 0.1f;
  cv::Mat depth = real.depth.clone(), normals = real.normals.clone(), mask;
  const int replaced = applyHeightfield(bump, k, depth, normals, &mask);
  EXPECT_GT(replaced, 2000);
  GBuffer gb(glContext(), k);
  gb.setRealSurfaces({depth, normals, real.color, {}}, {RealMaterial{}});
  gb.fill({});
  const GBufferImages g = gb.download();
  const double H = bump.height, R = bump.radius;
  double worstHeight = 0.0, worstAngle = 0.0;
  int checked = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      if (!mask.at<std::uint8_t>(v, u)) continue;
      const double z = g.depth.at<float>(v, u);
      const Eigen::Vector3d p((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
      const Eigen::Vector3d up(0, 0, -1), c(0, 0, 1.2);
      const double s = (p - c).dot(up);
      const Eigen::Vector3d d = p - c - s * up;
      const double rho = d.norm();
      // h(rho) = H (1 + cos(pi rho / R)) / 2, h' = -H pi / (2 R) sin(pi rho / R).
      worstHeight = std::max(worstHeight, std::abs(s - 0.5 * H * (1 + std::cos(M_PI * rho / R))));
      const double slope = -H * M_PI / (2 * R) * std::sin(M_PI * rho / R);
      const Eigen::Vector3d expectedN =
          (up - slope * (rho > 0 ? Eigen::Vector3d(d / rho) : Eigen::Vector3d::Zero()))
              .normalized();
      const cv::Vec3f gn = g.normal.at<cv::Vec3f>(v, u);
      worstAngle = std::max(worstAngle, angleDeg({gn[0], gn[1], gn[2]}, expectedN.cast<float>()));
      ++checked;
    }
  }
  EXPECT_EQ(checked, replaced);
  EXPECT_LT(worstHeight, 1e-4);  // metres: root finding and float depth
  EXPECT_LT(worstAngle, 0.1);    // degrees: the 24-bit encoding
}

TEST(GBuffer, WrongInputSizesArePreconditionErrors) {
  const CameraIntrinsics k = test::smallCamera();
  GBuffer gb(glContext(), k);
  const cv::Mat small = cv::Mat::zeros(10, 10, CV_32FC1);
  EXPECT_THROW(gb.setRealSurfaces({small, small, small, {}}, {RealMaterial{}}), PreconditionError);
}

}  // namespace
}  // namespace geomr
