#pragma once
// GeoMR error policy, one for every module (docs/design.md section 1).
//
// Library code never prints and never exits: it throws, and the application decides. The rule
// that picks the exception:
//  - A wrong in-memory argument is a PreconditionError: the caller broke a documented contract
//    (a negative radius, an image of the wrong type or size, see core/image_contract.hpp).
//  - Bad data from a file, stream or device is an InputError (FrameError for one frame of a
//    sequence): an unreadable file, a depth PNG of the wrong type, a malformed pose line, a
//    truncated recording. The message names the file (or option, or frame) and what was
//    expected. The same wrong cv::Mat type is an InputError when it was decoded from a file and a
//    PreconditionError when a caller passed it.
//  - A machine that lacks something GeoMR needs at run time (no EGL device, no sensor) is an
//    EnvironmentError.
// Applications catch geomr::Error at the top, print its one-line message and exit non-zero.

#include <stdexcept>
#include <string>

namespace geomr {

/// Base of every exception GeoMR throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A caller broke a documented precondition.
class PreconditionError : public Error {
 public:
  using Error::Error;
};

/// Input data is missing, unreadable or not what the format expects.
class InputError : public Error {
 public:
  using Error::Error;
};

/// One frame of a sequence could not be read; the source can go on with the next frame.
class FrameError : public InputError {
 public:
  FrameError(std::size_t index, const std::string& message)
      : InputError("frame " + std::to_string(index) + ": " + message), mIndex(index) {}
  std::size_t index() const { return mIndex; }

 private:
  std::size_t mIndex;
};

/// The machine lacks something GeoMR needs at run time (a sensor, a GL device).
class EnvironmentError : public Error {
 public:
  using Error::Error;
};

}  // namespace geomr
