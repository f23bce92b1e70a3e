// libFuzzer target for the audio reader; the body is gesturegru::fuzz::run_audio (fuzz_targets.h).
#define GESTUREGRU_FUZZ_TARGET run_audio
#include "fuzz_targets.h"
