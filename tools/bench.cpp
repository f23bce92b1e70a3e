// bench: times the nn module at the paper's shapes (B 16, H 1024, 27 audio / 54 motion features):
// one training iteration (forward + MSE + backward + clipped SGD step) and forward-only inference at
// batch 16 and 1, for the shallow (200 -> 20), pretraining (200 -> 15) and deep arrangements; also
// the machine's single-precision matrix-product rate (a large Eigen sgemm in the same run), the
// achieved GFLOP/s of the model's matrix products and the peak resident memory. Prints JSON with the
// same keys as tools/bench/pytorch_bench.py.
//
//   bench [--iterations N] [--threads N] [--only shallow|pretrain|deep] [--out FILE]
#include "gesturegru/nn/loss.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/nn/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <string>
#include <vector>

namespace nn = gesturegru::nn;
using Mat = nn::Matrix<float>;

namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

Mat random_matrix(nn::Rng& rng, Eigen::Index rows, Eigen::Index cols) {
  Mat m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  return m;
}

// Best-of-3 rate of a square single-precision product with Eigen (the machine's practical peak).
double sgemm_gflops(int n) {
  nn::Rng rng(7);
  const Mat a = random_matrix(rng, n, n), b = random_matrix(rng, n, n);
  Mat c(n, n);
  c.noalias() = a * b;  // warm-up
  double best = 1e30;
  for (int i = 0; i < 3; ++i) {
    const double t0 = now();
    c.noalias() = a * b;
    best = std::min(best, now() - t0);
  }
  return 2.0 * n * n * n / best / 1e9;
}

// Matrix-product FLOPs of one GRU over `steps` steps at batch B (forward; backward adds the state
// product, the two weight-gradient products and, if `input_grad`, the input-gradient product).
double gru_flops(double B, double steps, double D, double H, bool backward, bool input_grad) {
  const double n = B * steps;
  double f = 2 * n * D * 3 * H + 2 * n * H * 3 * H;  // input projection + recurrent product
  if (backward) f += 2 * n * 3 * H * H + 2 * n * 3 * H * H + 2 * n * 3 * H * D + (input_grad ? 2 * n * 3 * H * D : 0);
  return f;
}

double model_flops(const nn::Seq2SeqConfig& c, int B, bool backward) {
  const double H = c.hidden, Te = c.encoder_steps, To = c.decoder_steps, D = c.motion_dim;
  double f = gru_flops(B, Te, c.input_dim, H, backward, false);
  if (c.arrangement == nn::Arrangement::kSpeechDeep) f += gru_flops(B, Te, H, H, backward, true);
  f += gru_flops(B, To, D, H, backward, true);
  f += 2.0 * B * To * H * D * (backward ? 3 : 1);  // output projection (+ dH, dW_o)
  return f;
}

struct Timing {
  double mean = 0;
  double best = 0;
};

template <class F>
Timing time_it(int iterations, F&& f) {
  f();  // warm-up: allocates the workspaces
  Timing t;
  t.best = 1e30;
  double total = 0;
  for (int i = 0; i < iterations; ++i) {
    const double t0 = now();
    f();
    const double dt = now() - t0;
    total += dt;
    t.best = std::min(t.best, dt);
  }
  t.mean = total / iterations;
  return t;
}

nlohmann::json run_case(const std::string& name, nn::Arrangement arrangement, int iterations) {
  const nn::Seq2SeqConfig config = nn::Seq2SeqConfig::paper(arrangement);
  nn::Seq2Seq<float> model(config);
  nn::Rng rng(1);
  model.initialize(rng);
  const int B = 16;
  const Mat input = random_matrix(rng, B * config.encoder_steps, config.input_dim);
  const Mat pose = random_matrix(rng, B, config.motion_dim);
  const Mat target = random_matrix(rng, B * config.decoder_steps, config.motion_dim);
  nn::OptimizerOptions options;  // Martinez: SGD 0.005, clip 5
  nn::Optimizer<float> optimizer(options, model.parameters(), model.gradients());
  Mat d_pred;
  double loss = 0;
  const Timing train = time_it(iterations, [&] {
    model.zero_grad();
    loss = nn::mse_loss(model.forward(input, pose), target, &d_pred);
    model.backward(d_pred);
    optimizer.step();
  });
  const Timing infer16 = time_it(iterations, [&] { model.forward(input, pose); });
  const Mat input1 = input.topRows(config.encoder_steps);
  const Mat pose1 = pose.topRows(1);
  const Timing infer1 = time_it(iterations, [&] { model.forward(input1, pose1); });
  const double train_flops = model_flops(config, B, true);
  nlohmann::json j;
  j["arrangement"] = nn::to_string(arrangement);
  j["batch"] = B;
  j["hidden"] = config.hidden;
  j["encoder_steps"] = config.encoder_steps;
  j["decoder_steps"] = config.decoder_steps;
  j["parameters"] = model.parameter_count();
  j["train_s_per_iter"] = train.mean;
  j["train_s_per_iter_best"] = train.best;
  j["train_gflop_per_iter"] = train_flops / 1e9;
  j["train_gflops"] = train_flops / train.mean / 1e9;
  j["infer_b16_s"] = infer16.mean;
  j["infer_b16_gflops"] = model_flops(config, B, false) / infer16.mean / 1e9;
  j["infer_b1_s"] = infer1.mean;
  j["final_loss"] = loss;
  j["peak_rss_mb_so_far"] = peak_rss_mb();
  std::cerr << name << ": train " << train.mean << " s/iter (best " << train.best << "), infer B16 "
            << infer16.mean << " s, B1 " << infer1.mean << " s\n";
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Times the GRU seq2seq model at the paper's shapes"};
  int iterations = 5, threads = 0;
  std::string only, out;
  app.add_option("--iterations", iterations, "Timed iterations per measurement (after one warm-up)")
      ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Threads for the matrix products (0 = all cores)");
  app.add_option("--only", only, "Run one case: shallow, pretrain or deep")
      ->check(CLI::IsMember({"shallow", "pretrain", "deep"}));
  app.add_option("--out", out, "Also write the JSON to this file");
  CLI11_PARSE(app, argc, argv);
  try {
    nn::set_num_threads(threads);
    nlohmann::json result;
    result["implementation"] = "gesturegru-eigen";
    result["threads"] = nn::num_threads();
    result["sgemm_gflops"] = sgemm_gflops(2048);
    const std::vector<std::pair<std::string, nn::Arrangement>> cases = {
        {"shallow", nn::Arrangement::kSpeechShallow},
        {"pretrain", nn::Arrangement::kMotionPretrain},
        {"deep", nn::Arrangement::kSpeechDeep}};
    for (const auto& [name, arrangement] : cases) {
      if (!only.empty() && only != name) continue;
      result["cases"][name] = run_case(name, arrangement, iterations);
    }
    result["peak_rss_mb"] = peak_rss_mb();
    const std::string text = result.dump(2) + "\n";
    std::cout << text;
    if (!out.empty()) gesturegru::write_file_atomically(out, text);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench: " << e.what() << "\n";
    return gesturegru::exit_code(e);
  }
}
