// The differential G-Buffer against analytic geometry: occlusion of a sphere by real depth,
// real-surface materials (docs/design.md section 6, thesis Eq. 3.1 / 3.2), normal encoding,
// heightfield manipulation.

#include <cmath>

#include <gtest/gtest.h>

#include "geomr/core/error.hpp"
#include "geomr/gbuffer/gbuffer.hpp"
#include "geomr/gbuffer/manipulation.hpp"
#include "geomr/gl/gl_context.hpp"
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

TEST(Mesh, MissingAndMalformedFilesAreInputErrors) {
  EXPECT_THROW(loadMesh("/nonexistent/mesh.obj"), InputError);
  test::TempDir dir;
  test::writeText(dir / "bad.ply",
                  "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                  "end_header\n0\n");
  EXPECT_THROW(loadMesh(dir / "bad.ply"), InputError);
  test::writeText(dir / "mesh.xyz", "1 2 3\n");
  EXPECT_THROW(loadMesh(dir / "mesh.xyz"), InputError);
}

TEST(Mesh, ObjAndPlyTetrahedronLoadAlike) {
  test::TempDir dir;
  test::writeText(dir / "t.obj",
                  "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                  "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
  test::writeText(dir / "t.ply",
                  "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
                  "end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  const Mesh a = loadMesh(dir / "t.obj"), b = loadMesh(dir / "t.ply");
  EXPECT_EQ(a.triangleCount(), 4u);
  EXPECT_EQ(b.triangleCount(), 4u);
  EXPECT_TRUE(a.bounds().max().isApprox(Eigen::Vector3f(1, 1, 1)));
  EXPECT_TRUE(b.bounds().max().isApprox(Eigen::Vector3f(1, 1, 1)));
}

TEST(Mesh, GltfTriangleWithNodeTranslation) {
  // One triangle (0,0,0), (1,0,0), (0,1,0) in an embedded buffer, its node moved by (0, 0, 2).
  test::TempDir dir;
  test::writeText(dir / "t.gltf", R"({
  "asset": {"version": "2.0"},
  "scene": 0, "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0, "translation": [0, 0, 2]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
  "buffers": [{"byteLength": 44,
    "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIAAAA="}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                  {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                 "min": [0, 0, 0], "max": [1, 1, 0]},
                {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]
})");
  const Mesh m = loadMesh(dir / "t.gltf");
  ASSERT_EQ(m.triangleCount(), 1u);
  EXPECT_TRUE(m.positions[1].isApprox(Eigen::Vector3f(1, 0, 2)));
  // Computed normal of the counter-clockwise triangle: +z.
  EXPECT_TRUE(m.normals[0].isApprox(Eigen::Vector3f(0, 0, 1)));
  test::writeText(dir / "bad.gltf", "{\"asset\": ");
  EXPECT_THROW(loadMesh(dir / "bad.gltf"), InputError);
}

}  // namespace
}  // namespace geomr
