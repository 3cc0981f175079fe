#include "geomr/core/image_contract.hpp"

#include "geomr/core/error.hpp"

namespace geomr {

namespace {

std::string sizeText(cv::Size s) {
  return std::to_string(s.width) + " x " + std::to_string(s.height);
}

}  // namespace

std::string describeImage(const cv::Mat& image) {
  if (image.empty()) return "an empty image";
  return cv::typeToString(image.type()) + " " + sizeText(image.size());
}

void requireImage(const cv::Mat& image, int type, cv::Size size, std::string_view who,
                  std::string_view what) {
  const bool sizeOk = size.empty() || image.size() == size;
  if (!image.empty() && image.type() == type && sizeOk) return;
  std::string expected = cv::typeToString(type);
  expected += size.empty() ? std::string(" (any size)") : " of " + sizeText(size);
  throw PreconditionError(std::string(who) + ": " + std::string(what) + " must be " + expected +
                          ", got " + describeImage(image));
}

void requireOptionalImage(const cv::Mat& image, int type, cv::Size size, std::string_view who,
                          std::string_view what) {
  if (!image.empty()) requireImage(image, type, size, who, what);
}

}  // namespace geomr
