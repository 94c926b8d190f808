// The suite runs as one process sharing one OpenCL context (Runtime::shared()); kernels are cached
// in the build folder (POCL_CACHE_DIR, set by ctest and here).
#include <gtest/gtest.h>

#include <cstdlib>

int main(int argc, char** argv) {
  setenv("POCL_CACHE_DIR", AMORTILE_BUILD_DIR "/pocl-cache", 0);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
