// libFuzzer target for the checkpoint reader; the body is gesturegru::fuzz::run_checkpoint (fuzz_targets.h).
#define GESTUREGRU_FUZZ_TARGET run_checkpoint
#include "fuzz_targets.h"
