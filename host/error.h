#pragma once
// Errors travel as exceptions inside the library; the command line translates them once
// (host/main.cpp) into a message and an exit code.
#include <stdexcept>
#include <string>

namespace amortile {

// Exit codes, documented in `amortile --help`.
enum ExitCode : int { kExitOk = 0, kExitBadInput = 1, kExitDevice = 2 };

// Bad input from the user: a file, an option, a value. The message names it and says what to do.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The OpenCL device or runtime failed (no platform, out of memory, a kernel that does not build).
struct DeviceError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace amortile
