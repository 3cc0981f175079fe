#pragma once
// GeoMR error policy (one for every module).
//
// Library code never prints and never exits. Two kinds of failure:
//  - Caller misuse (a violated precondition: negative radius, empty image where one is required)
//    throws PreconditionError.
//  - Bad input or a failing environment (unreadable file, wrong image type, malformed pose line,
//    no EGL device, no OpenNI2 sensor) throws InputError or EnvironmentError, with a message that
//    names the file or value and what was expected.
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
