// The known-pixel mask of `geomr inpaint --mask`. Its reader, readMask() in
// apps/geomr/cmd_inpaint.cpp, is private to the command; it is cv::imread(path,
// cv::IMREAD_GRAYSCALE) after a regular-file check, with OpenCV's exceptions turned into
// InputErrors, repeated here call for call. What this finds is what OpenCV's decoders do to
// readMask(): crashes, hangs, huge allocations. OpenCV is not instrumented, so libFuzzer has no
// coverage to follow here: the mutations start from the seeds blindly (docs/reliability.md).

#include <opencv2/imgcodecs.hpp>

#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = geomr::fuzz::inputFile("mask.png", data, size);
  geomr::fuzz::expectOnlyGeomrErrors("fuzz_mask", [&] {
    try {
      cv::imread(path, cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception& e) {
      throw geomr::InputError("mask '" + path + "' cannot be decoded (OpenCV: " + e.err + ")");
    }
  });
  return 0;
}
