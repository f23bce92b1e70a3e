// libFuzzer target for the config reader; the body is gesturegru::fuzz::run_config (fuzz_targets.h).
#define GESTUREGRU_FUZZ_TARGET run_config
#include "fuzz_targets.h"
