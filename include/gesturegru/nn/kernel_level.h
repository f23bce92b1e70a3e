// The instruction-set level the model's kernels run at (the GEMMs of training and inference, the
// GRU gates, the decoder's matrix-vector products). A portable build carries the kernels compiled
// for x86-64 (SSE2), x86-64-v2 (SSE4.2), x86-64-v3 (AVX2 + FMA) and x86-64-v4 (AVX-512) and runs
// the highest one the CPU supports, as OpenBLAS and oneDNN do; a -DGESTUREGRU_NATIVE=ON build has
// one level, "native". The choice is made once per process, on first use.
//
// The environment variable GESTUREGRU_KERNELS=<level> asks for a lower level (to compare levels or
// to reproduce another machine's rounding); a level that is not built in or that the CPU lacks is
// a ConfigError naming the variable and the levels available.
#pragma once

#include <string>
#include <vector>

namespace gesturegru::nn {

// The level in use, e.g. "x86-64-v4". Throws ConfigError for a bad GESTUREGRU_KERNELS.
std::string kernel_level();

// Levels built into this binary that this CPU can run, lowest first.
std::vector<std::string> available_kernel_levels();

// One line for --version, log headers and the bench: the level in use and why, e.g.
// "kernels x86-64-v4 (AVX-512; built: x86-64, x86-64-v2, x86-64-v3, x86-64-v4)".
std::string kernel_level_summary();

}  // namespace gesturegru::nn
