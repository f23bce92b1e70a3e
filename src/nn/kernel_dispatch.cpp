// Chooses the kernel level (kernel_level.h) from the CPU's features once per process.
#include "gesturegru/nn/kernel_level.h"

#include "gesturegru/util/error.h"
#include "kernels.h"

#include <cstdlib>
#include <cstring>
#include <string>

extern "C" const gesturegru::nn::detail::KernelLevelTable gesturegru_kernels_baseline;
extern "C" const gesturegru::nn::detail::KernelTable<double> gesturegru_kernels_baseline_double;
#ifdef GESTUREGRU_KERNEL_LEVELS
extern "C" const gesturegru::nn::detail::KernelLevelTable gesturegru_kernels_x86_64_v2;
extern "C" const gesturegru::nn::detail::KernelLevelTable gesturegru_kernels_x86_64_v3;
extern "C" const gesturegru::nn::detail::KernelLevelTable gesturegru_kernels_x86_64_v4;
#endif

namespace gesturegru::nn {
namespace detail {
namespace {

constexpr const char* kEnvironment = "GESTUREGRU_KERNELS";

struct Level {
  const KernelLevelTable* table;
  const char* features;  // what the level adds, for the summary line
  bool (*cpu_has)();
};

#ifdef GESTUREGRU_KERNEL_LEVELS
// The psABI levels' features (-march=x86-64-vN enables them all; the compiler may use any).
bool cpu_has_v2() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("sse4.2") && __builtin_cpu_supports("ssse3") && __builtin_cpu_supports("popcnt");
}
bool cpu_has_v3() {
  return cpu_has_v2() && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
         __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2");
}
bool cpu_has_v4() {
  return cpu_has_v3() && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl");
}
#endif
bool always() { return true; }

#ifdef GESTUREGRU_NATIVE_BUILD
constexpr const char* kBaselineFeatures = "-march=native";
#else
constexpr const char* kBaselineFeatures = "SSE2";
#endif

// Lowest first.
const Level kLevels[] = {
    {&gesturegru_kernels_baseline, kBaselineFeatures, &always},
#ifdef GESTUREGRU_KERNEL_LEVELS
    {&gesturegru_kernels_x86_64_v2, "SSE4.2", &cpu_has_v2},
    {&gesturegru_kernels_x86_64_v3, "AVX2 + FMA", &cpu_has_v3},
    {&gesturegru_kernels_x86_64_v4, "AVX-512", &cpu_has_v4},
#endif
};

std::string available_list() {
  std::string text;
  for (const auto& level : kLevels) {
    if (!level.cpu_has()) continue;
    text += (text.empty() ? "" : ", ") + std::string(level.table->name);
  }
  return text;
}

const Level& choose() {
  const char* wanted = std::getenv(kEnvironment);
  if (wanted && *wanted) {
    for (const auto& level : kLevels) {
      if (std::strcmp(level.table->name, wanted) == 0 && level.cpu_has()) return level;
    }
    throw ConfigError(std::string("environment variable ") + kEnvironment + "='" + wanted +
                      "': expected one of the kernel levels that this binary has and this CPU runs: " +
                      available_list());
  }
  const Level* best = &kLevels[0];
  for (const auto& level : kLevels) {
    if (level.cpu_has()) best = &level;
  }
  return *best;
}

const Level& chosen() {
  static const Level& level = choose();
  return level;
}

}  // namespace

template <>
const KernelTable<float>& kernels<float>() {
  return chosen().table->float_kernels;
}

template <>
const KernelTable<double>& kernels<double>() {
  return gesturegru_kernels_baseline_double;
}

const KernelLevelTable* kernel_level_table(const char* name) {
  for (const auto& level : kLevels) {
    if (std::strcmp(level.table->name, name) == 0) return level.cpu_has() ? level.table : nullptr;
  }
  return nullptr;
}

}  // namespace detail

std::string kernel_level() { return detail::chosen().table->name; }

std::vector<std::string> available_kernel_levels() {
  std::vector<std::string> names;
  for (const auto& level : detail::kLevels) {
    if (level.cpu_has()) names.push_back(level.table->name);
  }
  return names;
}

std::string kernel_level_summary() {
  const auto& level = detail::chosen();
  std::string built;
  for (const auto& l : detail::kLevels) built += (built.empty() ? "" : ", ") + std::string(l.table->name);
  return std::string("kernels ") + level.table->name + " (" + level.features + "; built: " + built + ")";
}

}  // namespace gesturegru::nn
