// libFuzzer target for the bvh reader; the body is gesturegru::fuzz::run_bvh (fuzz_targets.h).
#define GESTUREGRU_FUZZ_TARGET run_bvh
#include "fuzz_targets.h"
