// libFuzzer target for the c3d reader; the body is gesturegru::fuzz::run_c3d (fuzz_targets.h).
#define GESTUREGRU_FUZZ_TARGET run_c3d
#include "fuzz_targets.h"
