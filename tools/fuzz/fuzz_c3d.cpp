// libFuzzer target for the c3d reader; the body is gesturegru::fuzz::run_c3d (fuzz_targets.h).
#include "fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gesturegru::fuzz::run_c3d(data, size);
  return 0;
}
