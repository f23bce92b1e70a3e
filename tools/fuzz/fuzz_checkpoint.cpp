// libFuzzer target for the checkpoint reader; the body is gesturegru::fuzz::run_checkpoint (fuzz_targets.h).
#include "fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gesturegru::fuzz::run_checkpoint(data, size);
  return 0;
}
