// libFuzzer target for the bvh reader; the body is gesturegru::fuzz::run_bvh (fuzz_targets.h).
#include "fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gesturegru::fuzz::run_bvh(data, size);
  return 0;
}
