#include "geomr/normals/normal_blending.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "normal_detail.hpp"

namespace geomr {

namespace {

inline bool isSet(const cv::Vec3f& n) { return n.dot(n) > 0.25f; }

inline cv::Vec3f normalised(const cv::Vec3f& n) {
  const float len = std::sqrt(n.dot(n));
  return len > 0.0f ? n * (1.0f / len) : cv::Vec3f(0.0f, 0.0f, 0.0f);
}

/// Applies the shortest-arc rotation taking unit `from` onto unit `to` to `x` (Rodrigues).
inline cv::Vec3f rotateShortestArc(const cv::Vec3f& from, const cv::Vec3f& to, const cv::Vec3f& x) {
  const float c = from.dot(to);
  if (c <= -0.9999f) return x;  // opposite: no unique arc; such a reference is not a base
  const cv::Vec3f v = from.cross(to);
  return x * c + v.cross(x) + v * (v.dot(x) / (1.0f + c));
}

/// `base`^exponent per lane: repeated squaring for integer exponents up to 64 (std::pow was most
/// of the blending time), std::pow otherwise.
inline float power(float base, float exponent, int integer) {
  if (integer < 0) return std::pow(base, exponent);
  float result = 1.0f;
  for (int e = integer; e > 0; e >>= 1) {
    if (e & 1) result *= base;
    base *= base;
  }
  return result;
}
inline detail::lanes::Lanes power(const detail::lanes::Lanes& base, float exponent, int integer) {
  using detail::lanes::Lanes;
  if (integer < 0) {
    float b[Lanes::nlanes];
    cv::v_store(b, base);
    for (float& x : b) x = std::pow(x, exponent);
    return cv::v_load(b);
  }
  Lanes result = cv::v_setall_f32(1.0f), square = base;
  for (int e = integer; e > 0; e >>= 1) {
    if (e & 1) result = result * square;
    square = square * square;
  }
  return result;
}

/// Angle-weighted blending of row `o` (CV_32FC3 pixels, in place) with the reference row `r`.
void angleWeightedRow(float* o, const float* r, int w, float exponent) {
  using namespace detail::lanes;
  const int integer =
      exponent == std::floor(exponent) && exponent <= 64.0f ? static_cast<int>(exponent) : -1;
  forColumns(0, w, [&](auto lane, int u) {
    using T = decltype(lane);
    T ox, oy, oz, rx, ry, rz;
    load3(o + 3 * u, ox, oy, oz);
    load3(r + 3 * u, rx, ry, rz);
    const T zero = splat<T>(0.0f), quarter = splat<T>(0.25f);
    const T cosine = ox * rx + oy * ry + oz * rz;
    // Both set (isSet) and agreeing.
    const auto active = (ox * ox + oy * oy + oz * oz > quarter) &
                        (rx * rx + ry * ry + rz * rz > quarter) & (cosine > zero);
    if (!any(active)) return;  // no reference (or none agreeing) here: o stays
    const T weight = power(cosine, exponent, integer), rest = splat<T>(1.0f) - weight;
    const T nx = rx * weight + ox * rest, ny = ry * weight + oy * rest,
            nz = rz * weight + oz * rest;
    const T len = sqrt(nx * nx + ny * ny + nz * nz);
    const T inv = splat<T>(1.0f) / len;
    const auto positive = len > zero;
    store3(o + 3 * u, select(active, select(positive, nx * inv, zero), ox),
           select(active, select(positive, ny * inv, zero), oy),
           select(active, select(positive, nz * inv, zero), oz));
  });
}

}  // namespace

void NormalBlendingOptions::validate() const {
  if (mode != BlendMode::None && mode != BlendMode::AngleWeighted && mode != BlendMode::Rnm) {
    throw PreconditionError("NormalBlendingOptions: unknown mode");
  }
  if (!std::isfinite(exponent) || exponent <= 0.0f) {
    throw PreconditionError("NormalBlendingOptions: exponent " + std::to_string(exponent) +
                            " (expected finite and > 0)");
  }
  if (snapNearEdges < -1 || snapNearEdges > 64) {
    throw PreconditionError("NormalBlendingOptions: snapNearEdges " +
                            std::to_string(snapNearEdges) + " (expected -1..64 pixels)");
  }
  if (rnmRadius < 1 || rnmRadius > 31) {
    throw PreconditionError("NormalBlendingOptions: rnmRadius " + std::to_string(rnmRadius) +
                            " (expected 1..31 pixels)");
  }
}

cv::Mat blendNormals(const cv::Mat& normals, const cv::Mat& reference,
                     const NormalBlendingOptions& options) {
  options.validate();
  requireImage(normals, CV_32FC3, "blendNormals", "the normals");
  requireImage(reference, CV_32FC3, normals.size(), "blendNormals",
               "the reference (of the normals' size)");
  cv::Mat out = normals.clone();
  if (options.mode == BlendMode::None) return out;

  if (options.mode == BlendMode::AngleWeighted) {
    cv::parallel_for_(cv::Range(0, out.rows), [&](const cv::Range& rows) {
      for (int v = rows.start; v < rows.end; ++v) {
        angleWeightedRow(out.ptr<float>(v), reference.ptr<float>(v), out.cols, options.exponent);
      }
    });
    return out;
  }

  // Rnm: the local mean normal is the base the detail is measured against.
  cv::Mat mean;
  const int size = 2 * options.rnmRadius + 1;
  cv::boxFilter(normals, mean, CV_32F, cv::Size(size, size), cv::Point(-1, -1), false,
                cv::BORDER_REPLICATE);
  cv::parallel_for_(cv::Range(0, normals.rows), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      const cv::Vec3f* r = reference.ptr<cv::Vec3f>(v);
      const cv::Vec3f* m = mean.ptr<cv::Vec3f>(v);
      cv::Vec3f* o = out.ptr<cv::Vec3f>(v);
      for (int u = 0; u < normals.cols; ++u) {
        if (!isSet(o[u]) || !isSet(r[u])) continue;
        const cv::Vec3f base = normalised(m[u]);
        if (!isSet(base)) continue;
        o[u] = normalised(rotateShortestArc(base, r[u], o[u]));
      }
    }
  });
  return out;
}

namespace detail {

void blendNormals(const cv::Mat& normals, const cv::Mat& labels, const std::vector<Plane>& planes,
                  const NormalBlendingOptions& options, const cv::Mat& snap, cv::Mat& out) {
  requireOptionalImage(snap, CV_8UC1, labels.size(), "blendNormals",
                       "the snap mask (of the labels' size)");
  options.validate();
  requireImage(normals, CV_32FC3, "blendNormals", "the normals");
  requireImage(labels, CV_32SC1, normals.size(), "blendNormals",
               "the labels (of the normals' size)");
  if (options.mode != BlendMode::AngleWeighted) {
    out = geomr::blendNormals(normals, planeNormalImage(labels, planes), options);
    return;
  }
  std::vector<cv::Vec3f> table(planes.size() + 1, cv::Vec3f(0.0f, 0.0f, 0.0f));
  for (std::size_t i = 0; i < planes.size(); ++i) table[i + 1] = normalPixel(planes[i].normal);
  const int count = static_cast<int>(planes.size());
  out.create(normals.size(), CV_32FC3);
  cv::parallel_for_(cv::Range(0, out.rows), [&](const cv::Range& rows) {
    std::vector<cv::Vec3f> reference(out.cols);
    for (int v = rows.start; v < rows.end; ++v) {
      const int* l = labels.ptr<int>(v);
      const std::uint8_t* m = snap.empty() ? nullptr : snap.ptr<std::uint8_t>(v);
      const cv::Vec3f* n = normals.ptr<cv::Vec3f>(v);
      cv::Vec3f* o = out.ptr<cv::Vec3f>(v);
      for (int u = 0; u < out.cols; ++u) {
        const int index = (l[u] >= 0 && l[u] < count) ? l[u] + 1 : 0;
        reference[u] = table[index];
        // Snapped pixels take their plane's normal outright (the blend then keeps it).
        o[u] = m && m[u] && index > 0 && isSet(n[u]) ? table[index] : n[u];
      }
      angleWeightedRow(o[0].val, reference[0].val, out.cols, options.exponent);
    }
  });
}

}  // namespace detail

cv::Mat blendNormals(const cv::Mat& normals, const cv::Mat& labels,
                     const std::vector<Plane>& planes, const NormalBlendingOptions& options,
                     const cv::Mat& snap) {
  cv::Mat out;
  detail::blendNormals(normals, labels, planes, options, snap, out);
  return out;
}

cv::Mat proxyMeshNormalImage(const Mesh& mesh, const cv::Mat& depth, const CameraIntrinsics& k,
                             const RigidTransform& cameraToWorld, double maxDistance) {
  if (const std::string problem = mesh.inconsistency(); !problem.empty()) {
    throw PreconditionError("proxyMeshNormalImage: the proxy mesh: " + problem);
  }
  requireImage(depth, CV_32FC1, cv::Size(k.width, k.height), "proxyMeshNormalImage",
               "the depth (metres, of the intrinsics' size)");
  if (k.hasDistortion()) {
    throw PreconditionError("proxyMeshNormalImage: intrinsics with distortion are not supported");
  }
  const RigidTransform worldToCamera = cameraToWorld.inverse();
  std::vector<cv::Vec3f> cam(mesh.positions.size());
  for (std::size_t i = 0; i < cam.size(); ++i) {
    const Eigen::Vector3d p = worldToCamera * mesh.positions[i].cast<double>();
    cam[i] =
        cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  constexpr float kNear = 0.05f;  // metres; triangles reaching closer are skipped (no clipping)
  cv::Mat zbuffer(depth.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  cv::Mat out(depth.size(), CV_32FC3, cv::Scalar(0, 0, 0));
  for (std::size_t i = 0; i < mesh.triangleCount(); ++i) {
    const std::array<std::uint32_t, 3> t = mesh.triangle(i);
    const cv::Vec3f &a = cam[t[0]], &b = cam[t[1]], &c = cam[t[2]];
    if (a[2] < kNear || b[2] < kNear || c[2] < kNear) continue;
    cv::Vec3f n = (b - a).cross(c - a);
    const float len = std::sqrt(n.dot(n));
    if (!(len > 0.0f)) continue;
    n *= 1.0f / len;
    if (n.dot(a) > 0.0f) n = -n;  // towards the camera
    const float offset = -n.dot(a);
    auto project = [&](const cv::Vec3f& p) {
      return cv::Point2d(k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy);
    };
    const cv::Point2d pa = project(a), pb = project(b), pc = project(c);
    const int u0 = std::max(0, static_cast<int>(std::floor(std::min({pa.x, pb.x, pc.x}))));
    const int u1 = std::min(k.width - 1, static_cast<int>(std::ceil(std::max({pa.x, pb.x, pc.x}))));
    const int v0 = std::max(0, static_cast<int>(std::floor(std::min({pa.y, pb.y, pc.y}))));
    const int v1 =
        std::min(k.height - 1, static_cast<int>(std::ceil(std::max({pa.y, pb.y, pc.y}))));
    const double area = (pb.x - pa.x) * (pc.y - pa.y) - (pb.y - pa.y) * (pc.x - pa.x);
    if (std::abs(area) < 1e-12) continue;
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const double x = u, y = v;  // pixel centres at integer coordinates (OpenCV)
        const double w0 = (pb.x - x) * (pc.y - y) - (pb.y - y) * (pc.x - x);
        const double w1 = (pc.x - x) * (pa.y - y) - (pc.y - y) * (pa.x - x);
        const double w2 = (pa.x - x) * (pb.y - y) - (pa.y - y) * (pb.x - x);
        const bool inside =
            area > 0 ? (w0 >= 0 && w1 >= 0 && w2 >= 0) : (w0 <= 0 && w1 <= 0 && w2 <= 0);
        if (!inside) continue;
        // Depth of the triangle's plane along the pixel ray (x/z, y/z, 1).
        const cv::Vec3f ray(static_cast<float>((u - k.cx) / k.fx),
                            static_cast<float>((v - k.cy) / k.fy), 1.0f);
        const float denom = n.dot(ray);
        if (std::abs(denom) < 1e-6f) continue;
        const float z = -offset / denom;
        float& zb = zbuffer.at<float>(v, u);
        if (!(z > 0.0f) || z >= zb) continue;
        zb = z;
        const float measured = depth.at<float>(v, u);
        out.at<cv::Vec3f>(v, u) = (measured > 0.0f && std::abs(measured - z) <= maxDistance)
                                      ? n
                                      : cv::Vec3f(0.0f, 0.0f, 0.0f);
      }
    }
  }
  return out;
}

}  // namespace geomr
