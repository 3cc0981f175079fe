// Tests of the guided filter (He, Sun, Tang, TPAMI 2013) and its fast variant (He and Sun 2015):
// against OpenCV ximgproc on real Kinect depth, against a brute-force O(N r^2) reference of the
// validity-normalised definition, and on synthetic images whose answer is known analytically.
// Measured accuracy numbers are written as test properties (--gtest_output=xml shows them).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include "geomr/conditioning/guided_filter.hpp"
#include "geomr/core/error.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

constexpr double kEpsDepth = 1e-4;  // m^2, self-guided depth
constexpr double kEpsGrey = 1e-3;   // (grey in [0, 1])^2

/// Real Kinect v1 depth (7-Scenes redkitchen frame 0) in metres, 0 invalid.
cv::Mat realDepth() {
  const cv::Mat mm = cv::imread(test::dataPath("rgbd/7scenes-redkitchen/frame-000000.depth.png"),
                                cv::IMREAD_UNCHANGED);
  EXPECT_EQ(mm.type(), CV_16UC1);
  cv::Mat m;
  mm.convertTo(m, CV_32F, 1e-3);
  // 7-Scenes marks invalid depth as 65535 as well as 0.
  m.setTo(0.f, mm == 65535);
  return m;
}

/// The matching colour frame as RGB (GeoMR's channel order).
cv::Mat realRgb() {
  const cv::Mat bgr = cv::imread(test::dataPath("rgbd/7scenes-redkitchen/frame-000000.color.jpg"),
                                 cv::IMREAD_COLOR);
  EXPECT_FALSE(bgr.empty());
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  if (rgb.size() != cv::Size(640, 480))
    cv::resize(rgb, rgb, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  return rgb;
}

/// Grey guide as documented (Rec. 601 luma of RGB / 255), built with OpenCV for ximgproc.
cv::Mat greyOf(const cv::Mat& rgb) {
  cv::Mat f, g;
  rgb.convertTo(f, CV_32F, 1.0 / 255.0);
  cv::cvtColor(f, g, cv::COLOR_RGB2GRAY);
  return g;
}

/// Holes filled by repeated normalised Gaussian smoothing (a smooth inpaint), so the image is fully
/// valid and the masked filter must reduce to the standard one.
cv::Mat fillHoles(const cv::Mat& depth) {
  cv::Mat filled = depth.clone();
  cv::Mat valid;
  cv::compare(depth, 0, valid, cv::CMP_GT);
  for (int it = 0; it < 200 && cv::countNonZero(valid) < valid.rows * valid.cols; ++it) {
    cv::Mat w, num, den;
    valid.convertTo(w, CV_32F, 1.0 / 255.0);
    cv::GaussianBlur(filled.mul(w), num, cv::Size(0, 0), 4.0);
    cv::GaussianBlur(w, den, cv::Size(0, 0), 4.0);
    for (int y = 0; y < filled.rows; ++y) {
      for (int x = 0; x < filled.cols; ++x) {
        if (!valid.at<uchar>(y, x) && den.at<float>(y, x) > 1e-3f) {
          filled.at<float>(y, x) = num.at<float>(y, x) / den.at<float>(y, x);
          valid.at<uchar>(y, x) = 255;
        }
      }
    }
  }
  EXPECT_EQ(cv::countNonZero(valid), valid.rows * valid.cols);
  return filled;
}

/// Brute-force O(N r^2) evaluation of the documented definition: every mean a normalised sum over
/// the valid pixels of the window (truncated at the border), a and b where the window holds a
/// valid pixel, their means over where they are defined, invalid outputs 0, lone pixels keep p.
cv::Mat naiveGuided(const cv::Mat& p, const cv::Mat& I, const cv::Mat& valid, int r, double eps) {
  const int W = p.cols, H = p.rows;
  cv::Mat a(H, W, CV_64F, 0.0), b(H, W, CV_64F, 0.0), def(H, W, CV_8U, cv::Scalar(0)),
      cnt(H, W, CV_64F, 0.0);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      double n = 0, sI = 0, sp = 0, sII = 0, sIp = 0;
      for (int v = std::max(0, y - r); v <= std::min(H - 1, y + r); ++v) {
        for (int u = std::max(0, x - r); u <= std::min(W - 1, x + r); ++u) {
          if (!valid.at<uchar>(v, u)) continue;
          const double i = I.at<float>(v, u), q = p.at<float>(v, u);
          n += 1;
          sI += i;
          sp += q;
          sII += i * i;
          sIp += i * q;
        }
      }
      cnt.at<double>(y, x) = n;
      if (n == 0) continue;
      const double mI = sI / n, mp = sp / n;
      const double ak = (sIp / n - mI * mp) / (std::max(sII / n - mI * mI, 0.0) + eps);
      a.at<double>(y, x) = ak;
      b.at<double>(y, x) = mp - ak * mI;
      def.at<uchar>(y, x) = 1;
    }
  }
  cv::Mat q(H, W, CV_32F, 0.f);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      if (!valid.at<uchar>(y, x)) continue;
      if (cnt.at<double>(y, x) == 1) {
        q.at<float>(y, x) = p.at<float>(y, x);
        continue;
      }
      double n = 0, sa = 0, sb = 0;
      for (int v = std::max(0, y - r); v <= std::min(H - 1, y + r); ++v) {
        for (int u = std::max(0, x - r); u <= std::min(W - 1, x + r); ++u) {
          if (!def.at<uchar>(v, u)) continue;
          n += 1;
          sa += a.at<double>(v, u);
          sb += b.at<double>(v, u);
        }
      }
      q.at<float>(y, x) = static_cast<float>((sa * I.at<float>(y, x) + sb) / n);
    }
  }
  return q;
}

/// Largest |x - y| over pixels at least `border` from the image edge (and where mask != 0).
double maxAbsDiff(const cv::Mat& x, const cv::Mat& y, int border, const cv::Mat& mask = cv::Mat()) {
  const cv::Rect inner(border, border, x.cols - 2 * border, x.rows - 2 * border);
  cv::Mat d;
  cv::absdiff(x(inner), y(inner), d);
  double maxVal = 0;
  if (mask.empty()) {
    cv::minMaxLoc(d, nullptr, &maxVal);
  } else {
    cv::minMaxLoc(d, nullptr, &maxVal, nullptr, nullptr, mask(inner));
  }
  return maxVal;
}

/// A measured value for RecordProperty, in scientific notation.
std::string sci(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", v);
  return text;
}

GuidedFilterOptions options(int radius, double eps, int subsample = 1) {
  GuidedFilterOptions o;
  o.radius = radius;
  o.eps = eps;
  o.subsample = subsample;
  return o;
}

/// Random holes (fraction `fraction`, fixed seed) as a CV_8UC1 validity mask.
cv::Mat randomValidMask(cv::Size size, double fraction, uint64 seed) {
  cv::RNG rng(seed);
  cv::Mat u(size, CV_32F);
  rng.fill(u, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::Mat valid;
  cv::compare(u, fraction, valid, cv::CMP_GE);
  return valid;
}

/// Keeps the current OpenCV thread count across a test.
class ThreadsGuard {
 public:
  ThreadsGuard() : mThreads(cv::getNumThreads()) {}
  ~ThreadsGuard() { cv::setNumThreads(mThreads); }

 private:
  int mThreads;
};

// 1. A constant image is a fixed point: var = cov = 0 gives a = 0, b = the constant.

TEST(GuidedFilterConstant, UnchangedWithoutHoles) {
  const cv::Mat p(120, 160, CV_32F, cv::Scalar(2.5f));
  for (int s : {1, 2, 4}) {
    const cv::Mat q = guidedFilter(p, cv::Mat(), options(8, kEpsDepth, s));
    EXPECT_LE(maxAbsDiff(q, p, 0), 1e-6) << "subsample " << s;
  }
}

TEST(GuidedFilterConstant, UnchangedWithHolesAndOtherGuide) {
  cv::Mat p(120, 160, CV_32F, cv::Scalar(2.5f));
  const cv::Mat valid = randomValidMask(p.size(), 0.3, 7);
  p.setTo(0.f, ~valid);
  cv::Mat guide(p.size(), CV_8UC3);
  cv::randu(guide, 0, 256);
  for (int s : {1, 2, 4}) {
    for (const cv::Mat& g : {cv::Mat(), guide}) {
      const cv::Mat q = guidedFilter(p, g, options(8, kEpsDepth, s));
      EXPECT_LE(maxAbsDiff(q, cv::Mat(p.size(), CV_32F, cv::Scalar(2.5f)), 0, valid), 1e-6)
          << "subsample " << s << (g.empty() ? " self-guided" : " colour-guided");
      EXPECT_EQ(cv::countNonZero(q), cv::countNonZero(valid)) << "holes must stay 0";
    }
  }
}

// 2. Without holes the masked filter is the standard one: compare with OpenCV's ximgproc. The
// two differ only in their border handling (ximgproc reflects, GeoMR truncates the window), and
// an output pixel depends on input up to 2r away (a box of a and b, each a box of the input), so
// the comparison leaves out a border of 2r + 1 pixels. (With r + 1 the difference reaches 8e-4 m
// self-guided and 1.2e-2 m grey-guided on this frame, all of it from the border.)

TEST(GuidedFilterXimgproc, MatchesSelfGuidedOnFilledRealDepth) {
  const cv::Mat depth = fillHoles(realDepth());
  double lo = 0, hi = 0;
  cv::minMaxLoc(depth, &lo, &hi);
  const int r = 8;
  cv::Mat ref;
  cv::ximgproc::guidedFilter(depth, depth, ref, r, kEpsDepth, -1);
  const cv::Mat q = guidedFilter(depth, cv::Mat(), options(r, kEpsDepth));
  const double diff = maxAbsDiff(q, ref, 2 * r + 1);
  RecordProperty("max_abs_diff_m", sci(diff));
  RecordProperty("depth_range_m", sci(hi - lo));
  EXPECT_LE(diff, 1e-4 * (hi - lo));
  // The same through the reusable object with a float guide (self-guided detected by content).
  const GuidedFilter filter(depth, options(r, kEpsDepth));
  EXPECT_LE(maxAbsDiff(filter.filter(depth), q, 0), 0.0);
}

TEST(GuidedFilterXimgproc, MatchesGreyGuidedOnFilledRealDepth) {
  const cv::Mat depth = fillHoles(realDepth());
  const cv::Mat rgb = realRgb();
  double lo = 0, hi = 0;
  cv::minMaxLoc(depth, &lo, &hi);
  const int r = 8;
  cv::Mat ref;
  cv::ximgproc::guidedFilter(greyOf(rgb), depth, ref, r, kEpsGrey, -1);
  const cv::Mat q = guidedFilter(depth, rgb, options(r, kEpsGrey));
  const double diff = maxAbsDiff(q, ref, 2 * r + 1);
  RecordProperty("max_abs_diff_m", sci(diff));
  EXPECT_LE(diff, 1e-4 * (hi - lo));
  // CV_8UC1 grey guide: g / 255.
  cv::Mat grey8;
  cv::cvtColor(rgb, grey8, cv::COLOR_RGB2GRAY);
  cv::Mat grey8f;
  grey8.convertTo(grey8f, CV_32F, 1.0 / 255.0);
  cv::ximgproc::guidedFilter(grey8f, depth, ref, r, kEpsGrey, -1);
  EXPECT_LE(maxAbsDiff(guidedFilter(depth, grey8, options(r, kEpsGrey)), ref, 2 * r + 1),
            1e-4 * (hi - lo));
}

// 3. Edge-preserving smoothing (TPAMI 2013, Sec. 3.2): across a 1 m step var >> eps keeps a ~ 1,
// on the flat parts var ~ sigma^2 = 2.5e-5 < eps pulls a towards 0 (averaging).

TEST(GuidedFilterEdge, StepEdgeStaysSharpAndNoiseDrops) {
  const int W = 256, H = 96, step = 128, r = 8;
  cv::Mat p(H, W, CV_32F);
  p.colRange(0, step).setTo(1.f);
  p.colRange(step, W).setTo(2.f);
  cv::Mat noise(H, W, CV_32F);
  cv::RNG(12345).fill(noise, cv::RNG::NORMAL, 0.0, 0.005);
  p += noise;
  const cv::Mat q = guidedFilter(p, cv::Mat(), options(r, kEpsDepth));

  // 10-90 % transition width of every interior row profile, crossings interpolated linearly.
  double worstWidth = 0;
  for (int y = r; y < H - r; ++y) {
    const float* row = q.ptr<float>(y);
    auto crossing = [&](float level) {
      for (int x = step - 3 * r; x < step + 3 * r; ++x) {
        if (row[x] < level && row[x + 1] >= level)
          return x + (level - row[x]) / (row[x + 1] - row[x]);
      }
      return std::numeric_limits<float>::infinity();
    };
    worstWidth = std::max(worstWidth, static_cast<double>(crossing(1.9f) - crossing(1.1f)));
  }
  RecordProperty("worst_10_90_width_px", sci(worstWidth));
  EXPECT_LE(worstWidth, 2.0);

  // Noise on the flat parts, away from the edge and the border by more than 2r.
  const int m = 2 * r + 1;
  cv::Scalar mean, sdIn, sdOut;
  double ratio = std::numeric_limits<double>::infinity();
  for (const cv::Rect flat : {cv::Rect(m, m, step - 2 * m, H - 2 * m),
                              cv::Rect(step + m, m, W - step - 2 * m, H - 2 * m)}) {
    cv::meanStdDev(p(flat), mean, sdIn);
    cv::meanStdDev(q(flat), mean, sdOut);
    ratio = std::min(ratio, sdIn[0] / sdOut[0]);
  }
  RecordProperty("noise_reduction_factor", sci(ratio));
  EXPECT_GE(ratio, 3.0);
}

// 4. Invalid pixels take no part.

TEST(GuidedFilterInvalid, MaskedGarbageDoesNotLeak) {
  const int W = 160, H = 120;
  cv::Mat plane(H, W, CV_32F);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) plane.at<float>(y, x) = 1.5f + 0.004f * x + 0.002f * y;
  }
  const cv::Mat valid = randomValidMask(plane.size(), 0.2, 99);
  cv::Mat garbage(plane.size(), CV_32F);
  cv::randu(garbage, -100.0, 100.0);
  cv::Mat withGarbage = plane.clone();
  garbage.copyTo(withGarbage, ~valid);
  cv::Mat withZeros = plane.clone();
  withZeros.setTo(0.f, ~valid);
  cv::Mat withNaN = plane.clone();
  withNaN.setTo(std::numeric_limits<float>::quiet_NaN(), ~valid);
  withNaN.at<float>(0, 0) = std::numeric_limits<float>::infinity();  // +inf is invalid too
  cv::Mat validNaN = valid.clone();
  validNaN.at<uchar>(0, 0) = 0;

  for (int s : {1, 4}) {
    const GuidedFilterOptions o = options(8, kEpsDepth, s);
    const cv::Mat reference = guidedFilter(withZeros, cv::Mat(), o);
    const cv::Mat masked = guidedFilter(withGarbage, cv::Mat(), o, valid);
    EXPECT_LE(maxAbsDiff(masked, reference, 0), 1e-5) << "subsample " << s;
    EXPECT_EQ(cv::countNonZero(masked), cv::countNonZero(valid)) << "holes must output 0";
    const cv::Mat fromNaN = guidedFilter(withNaN, cv::Mat(), o);
    EXPECT_EQ(cv::countNonZero(fromNaN != fromNaN), 0) << "NaN propagated, subsample " << s;
    EXPECT_LE(maxAbsDiff(fromNaN, guidedFilter(withZeros, cv::Mat(), o, validNaN), 0), 1e-5);
    // A NaN under a mask that claims it valid is still invalid.
    const cv::Mat nanMasked = guidedFilter(withNaN, cv::Mat(), o, valid);
    EXPECT_EQ(cv::countNonZero(nanMasked != nanMasked), 0);
    // Guided by another image: the guide's values under holes do not matter either.
    cv::Mat guide = plane.clone();
    const cv::Mat g1 = guidedFilter(withGarbage, guide, o, valid);
    garbage.copyTo(guide, ~valid);
    EXPECT_LE(maxAbsDiff(guidedFilter(withGarbage, guide, o, valid), g1, 0), 1e-5);
  }
  // Exact filter on valid pixels: the filtered plane with its holes, by the definition.
  EXPECT_LE(maxAbsDiff(guidedFilter(withGarbage, cv::Mat(), options(8, kEpsDepth), valid),
                       naiveGuided(withZeros, withZeros, valid, 8, kEpsDepth), 0),
            1e-5);
}

TEST(GuidedFilterInvalid, MatchesBruteForceOnRealDepthWithHoles) {
  // A crop of the real frame that holds real Kinect holes (the invalid border and shadows).
  const cv::Mat depth = realDepth();
  const cv::Mat rgb = realRgb();
  const cv::Rect crop(0, 0, 160, 120);
  const cv::Mat p = depth(crop).clone();
  const cv::Mat valid = p > 0;
  ASSERT_GT(cv::countNonZero(~valid), 0) << "the crop should hold holes";
  for (int r : {3, 8}) {
    const cv::Mat q = guidedFilter(p, cv::Mat(), options(r, kEpsDepth));
    const double selfDiff = maxAbsDiff(q, naiveGuided(p, p, valid, r, kEpsDepth), 0);
    EXPECT_LE(selfDiff, 1e-5) << "self-guided r " << r;
    const cv::Mat grey = greyOf(rgb(crop));
    const cv::Mat qg = guidedFilter(p, rgb(crop).clone(), options(r, kEpsGrey));
    const double greyDiff = maxAbsDiff(qg, naiveGuided(p, grey, valid, r, kEpsGrey), 0);
    EXPECT_LE(greyDiff, 1e-5) << "grey-guided r " << r;
    if (r == 8) {
      RecordProperty("self_max_abs_diff_m", sci(selfDiff));
      RecordProperty("grey_max_abs_diff_m", sci(greyDiff));
    }
  }
}

TEST(GuidedFilterInvalid, MatchesBruteForceOnOddSizesAndRadii) {
  // Sizes that are not multiples of the 4-pixel vector width or of the row segments, and radii
  // from 1 to beyond the image, so every window is cut by the border.
  cv::RNG rng(2024);
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(3, 5), cv::Size(17, 9), cv::Size(33, 20),
                              cv::Size(67, 41), cv::Size(130, 7)}) {
    for (int r : {1, 2, 5, 40}) {
      cv::Mat p(size, CV_32F), guide(size, CV_32F);
      rng.fill(p, cv::RNG::UNIFORM, 0.5, 4.0);
      rng.fill(guide, cv::RNG::UNIFORM, 0.0, 1.0);
      const cv::Mat valid = randomValidMask(size, 0.3, rng.next());
      p.setTo(0.f, ~valid);
      const std::string where = std::to_string(size.width) + "x" + std::to_string(size.height) +
                                " r " + std::to_string(r);
      EXPECT_LE(maxAbsDiff(guidedFilter(p, cv::Mat(), options(r, kEpsDepth)),
                           naiveGuided(p, p, valid, r, kEpsDepth), 0),
                1e-5)
          << "self-guided " << where;
      EXPECT_LE(maxAbsDiff(guidedFilter(p, guide, options(r, kEpsGrey)),
                           naiveGuided(p, guide, valid, r, kEpsGrey), 0),
                1e-5)
          << "guided " << where;
    }
  }
}

TEST(GuidedFilterInvalid, LonePixelKeepsItsValue) {
  cv::Mat p(60, 80, CV_32F, cv::Scalar(0.f));
  p.at<float>(30, 40) = 1.234f;          // alone in its window
  p(cv::Rect(0, 0, 10, 10)).setTo(3.f);  // a valid patch far away (> r)
  const cv::Mat q = guidedFilter(p, cv::Mat(), options(8, kEpsDepth));
  EXPECT_EQ(q.at<float>(30, 40), 1.234f);
  EXPECT_EQ(cv::countNonZero(q), 1 + 100);
}

// 5. Fast guided filter (He and Sun 2015).

TEST(GuidedFilterFast, CloseToExactOnRealDepth) {
  const cv::Mat depth = realDepth();
  const cv::Mat valid = depth > 0;
  const cv::Mat exact = guidedFilter(depth, cv::Mat(), options(8, kEpsDepth));
  for (int s : {2, 4}) {
    const cv::Mat fast = guidedFilter(depth, cv::Mat(), options(8, kEpsDepth, s));
    cv::Mat d;
    cv::absdiff(fast, exact, d);
    const double mad = cv::mean(d, valid)[0];
    double maxD = 0;
    cv::minMaxLoc(d, nullptr, &maxD, nullptr, nullptr, valid);
    RecordProperty("mean_abs_diff_m_s" + std::to_string(s), sci(mad));
    RecordProperty("max_abs_diff_m_s" + std::to_string(s), sci(maxD));
    // Measured on this frame: 0.12 mm (s = 2) and 0.31 mm (s = 4); the fast filter's error is at
    // depth edges, where a and b are interpolated across the edge (max ~3 and ~6 cm).
    EXPECT_LT(mad, s == 2 ? 0.5e-3 : 1e-3) << "subsample " << s;
    EXPECT_EQ(cv::countNonZero(fast), cv::countNonZero(valid)) << "holes must stay 0";
  }
}

TEST(GuidedFilterFast, SubsampleOneIsTheExactFilter) {
  const cv::Mat depth = realDepth();
  const cv::Mat rgb = realRgb();
  const cv::Mat exact = guidedFilter(depth, cv::Mat(), options(8, kEpsDepth));
  GuidedFilterOptions o = options(8, kEpsDepth, 1);
  EXPECT_LE(maxAbsDiff(guidedFilter(depth, cv::Mat(), o), exact, 0), 1e-6);
  EXPECT_LE(maxAbsDiff(GuidedFilter(rgb, options(8, kEpsGrey, 1)).filter(depth),
                       guidedFilter(depth, rgb, options(8, kEpsGrey)), 0),
            1e-6);
}

TEST(GuidedFilterFast, PreservesRampAwayFromBorder) {
  // Linear depth: the low-resolution a and b are exact, so is their bilinear upsampling.
  cv::Mat p(240, 320, CV_32F);
  for (int y = 0; y < p.rows; ++y) {
    for (int x = 0; x < p.cols; ++x) p.at<float>(y, x) = 1.0f + 0.01f * x + 0.005f * y;
  }
  const cv::Mat q = guidedFilter(p, cv::Mat(), options(8, kEpsDepth, 4));
  EXPECT_LE(maxAbsDiff(q, p, 3 * 8), 1e-4);
}

TEST(GuidedFilterFast, OddSizesAndSubsampling) {
  // Sizes that s does not divide: partial blocks at the right and bottom border.
  for (const cv::Size size : {cv::Size(101, 77), cv::Size(50, 13)}) {
    for (int s : {2, 3, 4}) {
      cv::Mat constant(size, CV_32F, cv::Scalar(1.75f));
      const cv::Mat valid = randomValidMask(size, 0.25, 5);
      constant.setTo(0.f, ~valid);
      const cv::Mat q = guidedFilter(constant, cv::Mat(), options(12, kEpsDepth, s));
      EXPECT_LE(maxAbsDiff(q, cv::Mat(size, CV_32F, cv::Scalar(1.75f)), 0, valid), 1e-6)
          << size << " s " << s;
      EXPECT_EQ(cv::countNonZero(q), cv::countNonZero(valid));
      cv::Mat ramp(size, CV_32F);
      for (int y = 0; y < size.height; ++y) {
        for (int x = 0; x < size.width; ++x) ramp.at<float>(y, x) = 1.f + 0.01f * x + 0.004f * y;
      }
      const int border = 2 * 12 + s;
      if (size.width > 2 * border + 4 && size.height > 2 * border + 4) {
        EXPECT_LE(
            maxAbsDiff(guidedFilter(ramp, cv::Mat(), options(12, kEpsDepth, s)), ramp, border),
            1e-4)
            << size << " s " << s;
      }
    }
  }
}

TEST(GuidedFilterColour, RgbGuideIsItsDocumentedGrey) {
  const cv::Mat depth = realDepth();
  const cv::Mat rgb = realRgb();
  const cv::Mat grey = greyOf(rgb);  // (0.299 R + 0.587 G + 0.114 B) / 255
  for (int s : {1, 4}) {
    EXPECT_LE(maxAbsDiff(guidedFilter(depth, rgb, options(8, kEpsGrey, s)),
                         guidedFilter(depth, grey, options(8, kEpsGrey, s)), 0),
              1e-5)
        << "subsample " << s;
  }
}

// 6. A linear ramp is preserved (the guided filter is exact for q = a I + b locally; a is the same
// in every window and mean(b) of a linear b is its centre value).

TEST(GuidedFilterRamp, SelfGuidedPreservesPlaneAwayFromBorder) {
  const int r = 8;
  cv::Mat p(200, 300, CV_32F);
  for (int y = 0; y < p.rows; ++y) {
    for (int x = 0; x < p.cols; ++x) p.at<float>(y, x) = 1.0f + 0.004f * x + 0.002f * y;
  }
  const cv::Mat q = guidedFilter(p, cv::Mat(), options(r, kEpsDepth));
  const double diff = maxAbsDiff(q, p, 2 * r + 1);
  RecordProperty("max_abs_diff_m", sci(diff));
  EXPECT_LE(diff, 1e-4);
  // Guided by the same plane given as a separate float guide: same answer.
  const cv::Mat guide = p.clone();
  EXPECT_LE(maxAbsDiff(guidedFilter(p * 2.f + 0.5f, guide, options(r, kEpsDepth)) - 0.5f,
                       guidedFilter(p * 2.f, guide, options(r, kEpsDepth)), 2 * r + 1),
            1e-4);
}

// Threads and reuse do not change the result.

TEST(GuidedFilterThreads, SameResultWithOneAndSeveralThreads) {
  const ThreadsGuard guard;
  const cv::Mat depth = realDepth();
  for (int s : {1, 4}) {
    cv::setNumThreads(1);
    const cv::Mat one = guidedFilter(depth, cv::Mat(), options(8, kEpsDepth, s));
    // Three threads make three bands, the middle one with halos on both sides.
    cv::setNumThreads(3);
    const cv::Mat three = guidedFilter(depth, cv::Mat(), options(8, kEpsDepth, s));
    EXPECT_LE(maxAbsDiff(one, three, 0), 1e-6) << "subsample " << s;
    const cv::Mat rgb = realRgb();
    cv::setNumThreads(1);
    const cv::Mat oneRgb = guidedFilter(depth, rgb, options(8, kEpsGrey, s));
    cv::setNumThreads(3);
    EXPECT_LE(maxAbsDiff(oneRgb, guidedFilter(depth, rgb, options(8, kEpsGrey, s)), 0), 1e-6);
  }
}

TEST(GuidedFilterClass, ReusedObjectMatchesFreeFunctionAndMoves) {
  const cv::Mat depth = realDepth();
  const cv::Mat rgb = realRgb();
  GuidedFilter filter(rgb, options(8, kEpsGrey));
  const cv::Mat first = filter.filter(depth);
  const cv::Mat second = filter.filter(depth * 1.01f);
  EXPECT_LE(maxAbsDiff(first, guidedFilter(depth, rgb, options(8, kEpsGrey)), 0), 0.0);
  EXPECT_LE(maxAbsDiff(second, guidedFilter(depth * 1.01f, rgb, options(8, kEpsGrey)), 0), 0.0);
  GuidedFilter moved(std::move(filter));
  EXPECT_LE(maxAbsDiff(moved.filter(depth), first, 0), 0.0);
}

// 7. Misuse throws PreconditionError.

TEST(GuidedFilterPreconditions, BadOptionsThrow) {
  EXPECT_NO_THROW(GuidedFilterOptions().validate());
  EXPECT_THROW(options(0, kEpsDepth).validate(), PreconditionError);
  EXPECT_THROW(options(8, 0.0).validate(), PreconditionError);
  EXPECT_THROW(options(8, -1e-4).validate(), PreconditionError);
  EXPECT_THROW(options(8, std::numeric_limits<double>::quiet_NaN()).validate(), PreconditionError);
  EXPECT_THROW(options(8, std::numeric_limits<double>::infinity()).validate(), PreconditionError);
  EXPECT_THROW(options(8, kEpsDepth, 0).validate(), PreconditionError);
  EXPECT_THROW(options(3, kEpsDepth, 4).validate(), PreconditionError);
  EXPECT_NO_THROW(options(4, kEpsDepth, 4).validate());
  try {
    options(-3, kEpsDepth).validate();
    FAIL() << "no throw";
  } catch (const PreconditionError& e) {
    EXPECT_NE(std::string(e.what()).find("-3"), std::string::npos) << e.what();
  }
  try {
    options(8, -2.5e-9).validate();
    FAIL() << "no throw";
  } catch (const PreconditionError& e) {
    EXPECT_NE(std::string(e.what()).find("-2.5e-09"), std::string::npos) << e.what();
  }
  const cv::Mat p(48, 64, CV_32F, cv::Scalar(1.f));
  EXPECT_THROW(guidedFilter(p, cv::Mat(), options(0, kEpsDepth)), PreconditionError);
  EXPECT_THROW(GuidedFilter(p, options(8, kEpsDepth, 16)), PreconditionError);
}

TEST(GuidedFilterPreconditions, BadImagesThrow) {
  const cv::Mat p(48, 64, CV_32F, cv::Scalar(1.f));
  const GuidedFilterOptions o = options(4, kEpsDepth);
  EXPECT_THROW(GuidedFilter(cv::Mat(), o), PreconditionError);
  EXPECT_THROW(GuidedFilter(cv::Mat(48, 64, CV_16UC1), o), PreconditionError);
  EXPECT_THROW(GuidedFilter(cv::Mat(48, 64, CV_32FC3), o), PreconditionError);
  const GuidedFilter filter(p, o);
  EXPECT_THROW(filter.filter(cv::Mat()), PreconditionError);
  EXPECT_THROW(filter.filter(cv::Mat(48, 64, CV_16UC1, cv::Scalar(1000))), PreconditionError);
  EXPECT_THROW(filter.filter(cv::Mat(48, 64, CV_64FC1, cv::Scalar(1.0))), PreconditionError);
  EXPECT_THROW(filter.filter(cv::Mat(40, 64, CV_32FC1, cv::Scalar(1.f))), PreconditionError);
  EXPECT_THROW(filter.filter(p, cv::Mat(48, 64, CV_32FC1)), PreconditionError);
  EXPECT_THROW(filter.filter(p, cv::Mat(40, 64, CV_8UC1)), PreconditionError);
  EXPECT_NO_THROW(filter.filter(p, cv::Mat(48, 64, CV_8UC1, cv::Scalar(1))));
  EXPECT_THROW(guidedFilter(cv::Mat(48, 64, CV_16UC1), cv::Mat(), o), PreconditionError);
  EXPECT_THROW(guidedFilter(p, cv::Mat(40, 64, CV_8UC3), o), PreconditionError);
  EXPECT_THROW(guidedFilter(p, cv::Mat(48, 64, CV_16UC1), o), PreconditionError);
  try {
    filter.filter(cv::Mat(40, 64, CV_32FC1, cv::Scalar(1.f)));
    FAIL() << "no throw";
  } catch (const PreconditionError& e) {
    // core/image_contract.hpp's message: expected and got, "W x H".
    EXPECT_NE(std::string(e.what()).find("of 64 x 48, got CV_32FC1 64 x 40"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace geomr
