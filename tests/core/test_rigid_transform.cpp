#include <cmath>
#include <string>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/core/rigid_transform.hpp"

namespace geomr {
namespace {

RigidTransform sample() {
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -0.5).normalized()).toRotationMatrix();
  return {r, Eigen::Vector3d(0.3, -1.2, 2.0)};
}

TEST(RigidTransform, InverseComposesToIdentity) {
  const RigidTransform t = sample();
  const RigidTransform i = t * t.inverse();
  EXPECT_LT((i.matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::Vector3d p(0.5, 0.25, -3.0);
  EXPECT_LT((t.inverse() * (t * p) - p).norm(), 1e-12);  // metres
}

TEST(RigidTransform, MatrixRoundTrip) {
  const RigidTransform t = sample();
  const RigidTransform back = RigidTransform::fromMatrix(t.matrix(), "test");
  EXPECT_LT((back.matrix() - t.matrix()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(RigidTransform, QuaternionMatchesAngleAxis) {
  // 90 degrees about +z: x -> y.
  const double s = std::sqrt(0.5);
  const RigidTransform t = RigidTransform::fromQuaternion(0, 0, s, s, {1, 2, 3}, "test");
  EXPECT_LT((t * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 3, 3)).norm(), 1e-12);
  EXPECT_NEAR(RigidTransform::angularDistance(t, RigidTransform()), M_PI / 2, 1e-12);
  // Unnormalised quaternions are normalised.
  const RigidTransform u = RigidTransform::fromQuaternion(0, 0, 2 * s, 2 * s, {1, 2, 3}, "test");
  EXPECT_LT((u.matrix() - t.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(RigidTransform::fromQuaternion(0, 0, 0, 0, {0, 0, 0}, "test"), InputError);
}

TEST(RigidTransform, RejectsNonRigidAndNonFiniteMatrices) {
  Eigen::Matrix4d m = sample().matrix();
  m(0, 0) *= 1.1;  // scaled: not a rotation
  EXPECT_THROW(RigidTransform::fromMatrix(m, "test"), InputError);
  m = sample().matrix();
  m(3, 0) = 0.5;
  EXPECT_THROW(RigidTransform::fromMatrix(m, "test"), InputError);
  m = sample().matrix();
  m(1, 3) = std::nan("");
  EXPECT_THROW(RigidTransform::fromMatrix(m, "test"), InputError);
  m = Eigen::Matrix4d::Identity();
  m(2, 2) = -1;  // a reflection has det -1
  EXPECT_THROW(RigidTransform::fromMatrix(m, "test"), InputError);
}

// Issue 20 A.1: a translation of 1e39 m is finite as a double but inf as a float downstream.
TEST(RigidTransform, RejectsTranslationsBeyondTheDocumentedRange) {
  auto messageOf = [](auto&& f) {
    try {
      f();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no InputError)");
  };
  Eigen::Matrix4d m = sample().matrix();
  m(0, 3) = 1e39;
  const std::string msg = messageOf([&] { RigidTransform::fromMatrix(m, "pose file 'p.txt'"); });
  EXPECT_NE(msg.find("pose file 'p.txt'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;
  // The bound is 1e5 m on each axis, inclusive, negative values alike.
  m(0, 3) = 1e5;
  m(2, 3) = -1e5;
  EXPECT_NO_THROW(RigidTransform::fromMatrix(m, "test"));
  m(2, 3) = -1.0001e5;
  EXPECT_THROW(RigidTransform::fromMatrix(m, "test"), InputError);
  const double s = std::sqrt(0.5);
  EXPECT_NO_THROW(RigidTransform::fromQuaternion(0, 0, s, s, {1e5, 0, 0}, "test"));
  const std::string q = messageOf([&] {
    RigidTransform::fromQuaternion(0, 0, s, s, {0, 1e30, 0}, "gt.txt:3");
  });
  EXPECT_NE(q.find("gt.txt:3"), std::string::npos) << q;
  EXPECT_NE(q.find("out of range"), std::string::npos) << q;
}

}  // namespace
}  // namespace geomr
