// libFuzzer target for the config reader; the body is gesturegru::fuzz::run_config (fuzz_targets.h).
#include "fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gesturegru::fuzz::run_config(data, size);
  return 0;
}
