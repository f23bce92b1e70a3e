// libFuzzer target for the audio reader; the body is gesturegru::fuzz::run_audio (fuzz_targets.h).
#include "fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gesturegru::fuzz::run_audio(data, size);
  return 0;
}
