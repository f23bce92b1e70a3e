// The run-time kernel levels (kernel_level.h, src/nn/kernels.h): the dispatcher picks the CPU's
// best level (a build whose GEMMs ran at SSE2 on an AVX2 CPU fails here, without timing anything),
// every level computes what the baseline computes, and each level's object exports nothing but its
// table (so no AVX2 / AVX-512 template instantiation can replace the baseline's at link time).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "../../src/nn/kernels.h"
#include "gesturegru/nn/kernel_level.h"
#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/rng.h"

namespace gesturegru::nn {
namespace {

using detail::GemmOrder;
using detail::KernelTable;

#if defined(__x86_64__)
bool cpu_has_avx2_fma() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
bool cpu_has_avx512() {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl");
}
#endif

TEST(KernelLevel, TheCpusBestLevelIsChosen) {
  const char* forced = std::getenv("GESTUREGRU_KERNELS");
  if (forced && *forced) GTEST_SKIP() << "GESTUREGRU_KERNELS=" << forced << " asks for a level";
  const std::string level = kernel_level();
  const auto available = available_kernel_levels();
  ASSERT_FALSE(available.empty());
  EXPECT_EQ(level, available.back()) << kernel_level_summary();
#if defined(__x86_64__)
  if (level == "native") return;  // -DGESTUREGRU_NATIVE=ON: the whole build is this CPU's
  if (cpu_has_avx512()) {
    EXPECT_EQ(level, "x86-64-v4") << "an AVX-512 CPU: " << kernel_level_summary();
  } else if (cpu_has_avx2_fma()) {
    EXPECT_EQ(level, "x86-64-v3") << "an AVX2 + FMA CPU: " << kernel_level_summary();
  }
  EXPECT_NE(level, "x86-64") << "GEMMs at SSE2 on a CPU with " << available.back();
  EXPECT_NE(kernel_level_summary().find(level), std::string::npos);
#endif
}

Matrix<float> random(Rng& rng, Eigen::Index rows, Eigen::Index cols, double scale = 1.0) {
  Matrix<float> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-scale, scale));
  return m;
}

// |a - b| <= 1e-5 * (1 + max |b|) elementwise: float sums in another order and with FMA.
void expect_close(const Matrix<float>& a, const Matrix<float>& b, const std::string& what) {
  ASSERT_EQ(a.rows(), b.rows());
  ASSERT_EQ(a.cols(), b.cols());
  ASSERT_GT(a.size(), 0);
  const double bound = 1e-5 * (1.0 + b.cwiseAbs().maxCoeff());
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), bound) << what;
}

// Every kernel of `level` on the same inputs as the baseline's.
void compare_with_baseline(const KernelTable<float>& level, const KernelTable<float>& base, const std::string& name) {
  Rng rng(11);
  const int m = 37, n = 45, k = 300;  // not multiples of any packet width; k spans two depth blocks
  const Matrix<float> a = random(rng, m, k), b = random(rng, k, n);
  // GEMM in each operand order (the column-major operand is the row-major transpose's data).
  const Matrix<float> bt = b.transpose(), at = a.transpose();
  struct Case {
    GemmOrder order;
    const float* a;
    Eigen::Index lda;
    const float* b;
    Eigen::Index ldb;
  };
  for (const Case& c : {Case{GemmOrder::kRowRow, a.data(), k, b.data(), n},
                        Case{GemmOrder::kRowCol, a.data(), k, bt.data(), k},
                        Case{GemmOrder::kColRow, at.data(), m, b.data(), n}}) {
    Matrix<float> out_level = Matrix<float>::Constant(m, n, 0.5f), out_base = out_level;
    for (auto [table, out] : {std::pair{&level, &out_level}, std::pair{&base, &out_base}}) {
      void* plan = table->gemm_create(m, n, k);
      table->gemm_run(plan, c.order, m, n, k, c.a, c.lda, c.b, c.ldb, out->data(), n, 0.75f);
      table->gemm_destroy(plan);
    }
    expect_close(out_level, out_base, name + " gemm order " + std::to_string(static_cast<int>(c.order)));
    expect_close(out_base, Matrix<float>::Constant(m, n, 0.5f) + 0.75f * a * b, "baseline gemm against Eigen");
  }
  // Packed left operand (rows 5.. of W, row-major) times R, over both depth blocks.
  const Eigen::Index rows = 29, r0 = 5, block = 256, cols = 7;
  const Matrix<float> w = random(rng, r0 + rows, k), r = random(rng, cols, k);
  const Eigen::Index offsets[2] = {0, (rows * block + 15) / 16 * 16};
  Matrix<float> out_level = Matrix<float>::Zero(cols, r0 + rows), out_base = out_level;
  for (auto [table, out] : {std::pair{&level, &out_level}, std::pair{&base, &out_base}}) {
    detail::PacketBuffer<float> packed(offsets[1] + rows * (k - block)), rhs(block * 8);
    table->pack_lhs(packed.data(), true, w.data(), k, r0, rows, 0, block);
    table->pack_lhs(packed.data() + offsets[1], true, w.data(), k, r0, rows, block, k - block);
    table->packed_product(out->data(), r0 + rows, r0, rows, packed.data(), offsets, 2, k, block, r.data(), k, cols,
                          1.0f, rhs.data());
  }
  expect_close(out_level, out_base, name + " packed product");
  expect_close(out_base.rightCols(rows), r * w.bottomRows(rows).transpose(), "baseline packed product against Eigen");
  // Gates forward and backward on one batch of N rows x H units.
  const int N = 3, H = 40;
  const Matrix<float> gates0 = random(rng, N, 4 * H, 2.0), h_prev = random(rng, N, H), gh = random(rng, N, 3 * H);
  const Matrix<float> b_hn = random(rng, 1, H), d_h0 = random(rng, N, H);
  Matrix<float> gates[2] = {gates0, gates0}, h_next[2] = {Matrix<float>(N, H), Matrix<float>(N, H)};
  Matrix<float> d_h[2] = {d_h0, d_h0}, dn[2] = {Matrix<float>(N, H), Matrix<float>(N, H)};
  const KernelTable<float>* tables[2] = {&level, &base};
  for (int i = 0; i < 2; ++i) {
    tables[i]->gates_forward(gates[i].data(), h_next[i].data(), h_prev.data(), gh.data(), b_hn.data(), N, H, H);
  }
  expect_close(h_next[0], h_next[1], name + " gates forward: h'");
  expect_close(gates[0], gates[1], name + " gates forward: r, z, n, ghn");
  for (int i = 0; i < 2; ++i) tables[i]->gates_backward(gates[i].data(), d_h[i].data(), dn[i].data(), h_prev.data(), N, H, H);
  expect_close(gates[0], gates[1], name + " gates backward");
  expect_close(d_h[0], d_h[1], name + " gates backward: dh z");
  // Row times transposed matrix, set and accumulated.
  const Matrix<float> x = random(rng, 1, k), wt = random(rng, n, k);
  Matrix<float> y[2] = {Matrix<float>::Constant(1, n, 2.0f), Matrix<float>::Constant(1, n, 2.0f)};
  for (int i = 0; i < 2; ++i) tables[i]->row_times_transpose(y[i].data(), x.data(), wt.data(), n, k, true);
  expect_close(y[0], y[1], name + " row times transpose");
  expect_close(y[1], Matrix<float>::Constant(1, n, 2.0f) + x * wt.transpose(), "baseline row times transpose");
}

TEST(KernelLevel, EveryLevelComputesWhatTheBaselineComputes) {
  const auto levels = available_kernel_levels();
  ASSERT_FALSE(levels.empty());
  const auto* base = detail::kernel_level_table(levels.front().c_str());
  ASSERT_NE(base, nullptr);
  for (const auto& name : levels) {
    SCOPED_TRACE(name);
    const auto* table = detail::kernel_level_table(name.c_str());
    ASSERT_NE(table, nullptr) << name << " is listed as available";
    EXPECT_EQ(table->name, name);
    compare_with_baseline(table->float_kernels, base->float_kernels, name);
  }
  EXPECT_EQ(detail::kernel_level_table("x86-64-v9"), nullptr);
}

TEST(KernelLevel, MatrixProductUsesTheChosenKernels) {
  Rng rng(3);
  const Matrix<float> a = random(rng, 300, 200), b = random(rng, 200, 250);
  Matrix<float> c;
  matrix_product(a, b, &c, 2);
  expect_close(c, a * b, "matrix_product");
  Matrix<float> bad(199, 3);
  EXPECT_THROW(matrix_product(a, bad, &c), ConfigError);
}

// Each level object (built by CMakeLists.txt into <build>/kernels/) defines one global symbol.
TEST(KernelLevel, EachLevelObjectExportsOnlyItsTable) {
  const std::filesystem::path folder = std::filesystem::path(GESTUREGRU_BINARY_DIR) / "kernels";
  std::vector<std::string> levels;
  for (const auto& name : available_kernel_levels()) {
    if (name.rfind("x86-64-v", 0) == 0) levels.push_back(name);
  }
  if (levels.empty()) GTEST_SKIP() << "this build has no run-time kernel levels (" << kernel_level_summary() << ")";
  for (const auto& name : levels) {
    std::string symbol = "gesturegru_kernels_" + name;
    for (auto& ch : symbol) ch = ch == '-' ? '_' : ch;
    const std::string object = (folder / ("kernels_" + symbol.substr(std::string("gesturegru_kernels_").size()) + ".o")).string();
    ASSERT_TRUE(std::filesystem::exists(object)) << object;
    // Defined symbols that are not local: global, weak and GNU-unique ones alike.
    const std::string command = "nm --defined-only --extern-only '" + object + "'";
    std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(command.c_str(), "r"), pclose);
    ASSERT_TRUE(pipe) << command;
    std::vector<std::string> globals;
    char line[4096];
    while (fgets(line, sizeof line, pipe.get())) globals.emplace_back(line);
    ASSERT_EQ(globals.size(), 1u) << command << ": " << (globals.empty() ? "nothing" : globals[0] + "...");
    EXPECT_NE(globals[0].find(" " + symbol), std::string::npos) << globals[0];
  }
}

}  // namespace
}  // namespace gesturegru::nn
