// bench: times the toolkit at the paper's shapes and prints JSON. Its cases, their keys and the
// options: docs/nn.md ("Benchmark").
//
// Every case runs in its own forked process, so that its "peak_rss_mb" (getrusage ru_maxrss of that
// process) is its own and not the high-water mark of the cases before it. The parent does no
// numerical work (no OpenMP thread pool exists when it forks: GNU libgomp does not survive a fork).
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/corpus/normalizer.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/kernel_level.h"
#include "gesturegru/nn/gru.h"
#include "gesturegru/nn/loss.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/util/rng.h"
#include "gesturegru/nn/seq2seq.h"
#include "gesturegru/render/figure_loader.h"
#include "gesturegru/render/renderer.h"
#include "gesturegru/train/cli.h"
#include "gesturegru/train/distributed.h"
#include "gesturegru/train/motion_stream_writer.h"
#include "gesturegru/train/predictor.h"
#include "gesturegru/train/stream_predictor.h"
#include "gesturegru/train/trained_model.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

#include <CLI/CLI.hpp>
extern "C" {
#include <libavutil/log.h>
}
#include <nlohmann/json.hpp>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <numeric>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace nn = gesturegru::nn;
namespace fs = std::filesystem;
using gesturegru::Rng;
using gesturegru::RuntimeFailure;
using Mat = nn::Matrix<float>;

namespace {

constexpr int kSampleRate = 44100;  // the Trinity recordings' rate

struct BenchOptions {
  int iterations = 5;            // timed runs per measurement (after one warm-up)
  double predict_minutes = 10;   // length of the predict / logmel WAV (the 10-minute file)
  int bvh_frames = 100000;       // frames of the long BVH (~28 min at 59.94 fps)
  std::string work_dir;          // temporary files of this run
  bool flush_denormals = true;   // FTZ + DAZ in the model and predict cases, as the library does
  double stream_seconds = 60;    // length of each real-time-paced stream of the stream case
};

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

Mat random_matrix(Rng& rng, Eigen::Index rows, Eigen::Index cols) {
  Mat m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  return m;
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
  double best = 1e30;
};

template <class F>
double time_once(F&& f) {
  const double t0 = now();
  f();
  return now() - t0;
}

// `before` runs untimed ahead of every run, e.g. to free the previous result so that a read does
// not hold two copies of a file at once (which would double the case's peak memory).
template <class F, class Before = void (*)()>
Timing time_it(int iterations, F&& f, Before before = [] {}) {
  before();
  f();  // warm-up: allocates the workspaces
  Timing t;
  for (int i = 0; i < iterations; ++i) {
    before();
    const double dt = time_once(f);
    t.mean += dt;
    t.best = std::min(t.best, dt);
  }
  t.mean /= iterations;
  return t;
}

// Best-of-3 rate of a square single-precision product through the model's GEMM kernel at the
// chosen level (the machine's practical peak for this build).
double sgemm_gflops(int n) {
  Rng rng(7);
  const Mat a = random_matrix(rng, n, n), b = random_matrix(rng, n, n);
  Mat c(n, n);
  return 2.0 * n * n * n / time_it(3, [&] { nn::matrix_product(a, b, &c); }).best / 1e9;
}

// Everything until end of file (or an error) from `fd`.
std::string read_all(int fd) {
  std::string text;
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return text;
    text.append(buffer, static_cast<std::size_t>(n));
  }
}

// ---------------------------------------------------------------------------------------------
// Model cases

nlohmann::json run_model_case(const std::string& name, nn::Arrangement arrangement, int iterations, bool flush) {
  const nn::ScopedFloatMode float_mode(flush);
  const nn::Seq2SeqConfig config = nn::Seq2SeqConfig::paper(arrangement);
  nn::Seq2Seq<float> model(config);
  Rng rng(1);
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
  // "peak_rss_mb_so_far" is kept from the single-process version; each case now has its own
  // process, so it equals "peak_rss_mb" up to the JSON written after it.
  const nlohmann::json j = {
      {"arrangement", nn::to_string(arrangement)}, {"batch", B}, {"hidden", config.hidden},
      {"encoder_steps", config.encoder_steps}, {"decoder_steps", config.decoder_steps},
      {"parameters", model.parameter_count()}, {"train_s_per_iter", train.mean}, {"train_s_per_iter_best", train.best},
      {"train_gflop_per_iter", train_flops / 1e9}, {"train_gflops", train_flops / train.mean / 1e9},
      {"infer_b16_s", infer16.mean}, {"infer_b16_gflops", model_flops(config, B, false) / infer16.mean / 1e9},
      {"infer_b1_s", infer1.mean}, {"final_loss", loss}, {"peak_rss_mb_so_far", peak_rss_mb()}};
  std::cerr << name << ": train " << train.mean << " s/iter (best " << train.best << "), infer B16 "
            << infer16.mean << " s, B1 " << infer1.mean << " s\n";
  return j;
}

// ---------------------------------------------------------------------------------------------
// Ranks case

// One rank's part of the step: this rank's share of `global_batch` windows through the paper's
// shallow model, the gradient sum over the ranks (train::GradientSum, 4 MB buckets as
// train.allreduce_bucket_mb), the clipped SGD step; timed without and with the overlap of
// train.allreduce_overlap (the decoder's buckets started from the backward pass, while the
// encoder's backward runs, with the communicator's progress thread), the two alternating step by
// step so that both see the same load. Rank 0's JSON has the means over the ranks.
nlohmann::json run_rank_step(gesturegru::train::Communicator& comm, int global_batch, int iterations, bool flush) {
  const nn::ScopedFloatMode float_mode(flush);
  const nn::Seq2SeqConfig config = nn::Seq2SeqConfig::paper(nn::Arrangement::kSpeechShallow);
  nn::Seq2Seq<float> model(config);
  Rng init(1);
  model.initialize(init);
  const auto share = gesturegru::train::share_of(static_cast<std::size_t>(global_batch), comm.rank(), comm.size());
  const int B = static_cast<int>(share.end - share.begin);
  Rng rng(100 + static_cast<std::uint64_t>(comm.rank()));
  const Mat input = random_matrix(rng, B * config.encoder_steps, config.input_dim);
  const Mat pose = random_matrix(rng, B, config.motion_dim);
  const Mat target = random_matrix(rng, B * config.decoder_steps, config.motion_dim);
  nn::OptimizerOptions options;
  nn::Optimizer<float> optimizer(options, model.parameters(), model.gradients());
  gesturegru::train::GradientSum sum(model.gradients(), 4.0);
  // The seconds from the decoder's gradients being complete to the end of the backward pass (the
  // encoder's backward: the time the decoder's sum can hide in).
  double decoder_done = 0;
  bool overlap = false;  // each module's sum started as soon as its gradients are complete
  const std::function<void(const std::string&)> module_done = [&](const std::string& module) {
    if (module == "decoder") decoder_done = now();
    if (overlap) sum.start_module(comm, module);
  };
  Mat d_pred;
  struct Times {
    double compute = 0, exchange = 0, total = 0, best_compute = 1e30, encoder_backward = 0;
  } times[2];  // [0] plain, [1] overlapped
  for (int i = 0; i <= 2 * iterations + 1; ++i) {  // i < 2: warm-up of each mode
    const int mode = i % 2;
    Times& m = times[mode];
    overlap = mode == 1;
    comm.set_background_progress(overlap);
    comm.barrier();
    const double t0 = now();
    model.zero_grad();
    double loss = nn::mse_loss(model.forward(input, pose), target, &d_pred);
    d_pred *= static_cast<float>(static_cast<double>(B) / global_batch);
    model.backward(d_pred, module_done);
    const double t1 = now();
    sum.finish(comm, &loss, 1);
    const double t2 = now();
    optimizer.step();
    const double t3 = now();
    if (i < 2) continue;
    m.compute += (t1 - t0) + (t3 - t2);
    m.best_compute = std::min(m.best_compute, (t1 - t0) + (t3 - t2));
    m.exchange += t2 - t1;
    m.total += t3 - t0;
    m.encoder_backward += t1 - decoder_done;
  }
  comm.set_background_progress(false);
  // The exchange alone: every rank starts it together (after a barrier), nothing to wait for.
  double alone = 0;
  for (int i = 0; i <= iterations; ++i) {
    double dummy = 0;
    comm.barrier();
    const double t0 = now();
    sum.finish(comm, &dummy, 1);
    if (i > 0) alone += now() - t0;
  }
  double means[10] = {times[0].total,    times[0].compute,          times[0].exchange, alone,
                      times[1].total,    times[1].compute,          times[1].exchange,
                      times[0].encoder_backward, times[1].encoder_backward, 0};
  for (double& m : means) m /= iterations;
  comm.allreduce_sum(means, 10);
  for (double& m : means) m /= comm.size();
  const double bytes = static_cast<double>(sum.bytes());
  // "allreduce_bytes_decoder": the part that can overlap the encoder's backward. Then without
  // overlap (train.allreduce_overlap false) the keys the scaling model reads; "compute_s_best" is
  // rank 0's fastest step, the least disturbed by other load.
  nlohmann::json j = {
      {"ranks", comm.size()}, {"global_batch", global_batch}, {"rank0_batch", B},
      {"threads_per_rank", nn::num_threads()}, {"parameters", model.parameter_count()},
      {"allreduce_bytes", sum.bytes()}, {"allreduce_bytes_decoder", sum.bytes("decoder")},
      {"allreduce_buckets", sum.buckets()}, {"s_per_iter", means[0]}, {"compute_s_per_iter", means[1]},
      {"compute_s_best", times[0].best_compute}, {"allreduce_in_step_s", means[2]}, {"encoder_backward_s", means[7]},
      {"allreduce_alone_s", means[3]},
      {"allreduce_alone_gbit_per_s", means[3] > 0 ? 8.0 * bytes / means[3] / 1e9 : 0.0}};
  // With overlap: the wait after the backward pass is what the overlap did not hide.
  j["overlap"] = {{"s_per_iter", means[4]},
                  {"compute_s_per_iter", means[5]},
                  {"compute_s_best", times[1].best_compute},
                  {"allreduce_in_step_s", means[6]},
                  {"encoder_backward_s", means[8]},
                  {"hidden_s", means[2] - means[6]},
                  {"hidden_fraction_of_allreduce_in_step", means[2] > 0 ? (means[2] - means[6]) / means[2] : 0.0},
                  {"speedup_over_plain", means[4] > 0 ? means[0] / means[4] : 0.0}};
  return j;
}

// Time per iteration on N nodes, from the one-rank steps at batch 16 (t16) and 2 (t2) (the
// fastest of the timed steps: under other load the mean mixes in the waits for a core)
// and the gradient bytes: a node computes its share b = ceil(B / N) in alpha + beta b seconds
// (the line through the two measurements, divided by `node_speed` for nodes faster than one
// thread here), then the ring allreduce of S bytes takes 2 (N-1)/N S / bandwidth + 2 (N-1) lambda
// (lambda = 20 us per TCP message step). Without overlap the step is compute + allreduce. With
// overlap the decoder's S_dec bytes are summed while the encoder's backward runs (the fraction
// `encoder_backward_share` of the compute, measured at batch 16), then the encoder's S - S_dec:
// compute + max(0, allreduce(S_dec) - encoder backward) + allreduce(S - S_dec). Speedup is over
// one node running the same global batch B alone.
nlohmann::json scaling_model(double t16, double t2, double bytes, double decoder_bytes, double encoder_backward_share) {
  const double beta = (t16 - t2) / 14.0, alpha = t2 - 2 * beta, lambda = 20e-6;
  nlohmann::json rows = nlohmann::json::array();
  for (double node_speed : {1.0, 16.0}) {
    for (double gbit : {10.0, 25.0, 100.0}) {
      for (int nodes : {4, 8, 16, 32, 64}) {
        for (int batch : {16, 32, 64, 128, 256, 512}) {
          nlohmann::json r = {{"node_speed", node_speed}, {"gbit_per_s", gbit}, {"nodes", nodes}, {"batch", batch}};
          if (batch < nodes) {
            r["feasible"] = false;  // a node would have no window
          } else {
            auto ring = [&](double s) { return 2.0 * (nodes - 1) / nodes * s * 8 / (gbit * 1e9) + 2.0 * (nodes - 1) * lambda; };
            const int b = (batch + nodes - 1) / nodes;
            const double compute = (alpha + beta * b) / node_speed;
            const double allreduce = ring(bytes);
            const double overlapped = compute + std::max(0.0, ring(decoder_bytes) - encoder_backward_share * compute) +
                                      ring(bytes - decoder_bytes);
            const double one = (alpha + beta * batch) / node_speed;
            r.update({{"feasible", true}, {"windows_per_node", b}, {"compute_s", compute}, {"allreduce_s", allreduce},
                      {"s_per_iter", compute + allreduce}, {"speedup", one / (compute + allreduce)},
                      {"efficiency", one / (compute + allreduce) / nodes}, {"overlap_s_per_iter", overlapped},
                      {"overlap_speedup", one / overlapped}});
          }
          rows.push_back(r);
        }
      }
    }
  }
  return {{"alpha_s", alpha}, {"beta_s_per_window", beta}, {"lambda_s", lambda}, {"allreduce_bytes", bytes},
          {"allreduce_bytes_decoder", decoder_bytes}, {"encoder_backward_share", encoder_backward_share},
          {"rows", rows}};
}

// This executable under `mpirun -np ranks` (--ranks-worker); rank 0's JSON, or an error.
// `transport` "tcp" keeps the ranks on TCP over loopback (as between nodes) instead of shared memory.
nlohmann::json run_ranks_under_mpirun(int ranks, int global_batch, int iterations, int threads, bool flush,
                                      const std::string& transport = "") {
  if (!gesturegru::train::mpi_available()) return {{"skipped", "the build has no MPI (GESTUREGRU_MPI)"}};
  if (std::system("command -v mpirun >/dev/null 2>&1") != 0) return {{"skipped", "mpirun not on PATH (openmpi-bin)"}};
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  std::string command = "mpirun --oversubscribe -np " + std::to_string(ranks);
  if (::geteuid() == 0) command += " --allow-run-as-root";
  if (transport == "tcp") command += " --mca btl self,tcp --mca btl_tcp_if_include lo";
  command += " '" + self + "' --ranks-worker --iterations " + std::to_string(iterations) + " --rank-threads " +
             std::to_string(threads) + " --rank-batch " + std::to_string(global_batch) +
             (flush ? "" : " --no-flush-denormals");
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) throw RuntimeFailure("cannot start: " + command);
  const std::string text = read_all(::fileno(pipe));
  const int status = ::pclose(pipe);
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (status != 0 || j.is_discarded()) {
    throw RuntimeFailure("'" + command + "' failed (status " + std::to_string(status) + "): " + text);
  }
  return j;
}

// ---------------------------------------------------------------------------------------------
// Subnormal case

bool is_subnormal(float x) { return std::fpclassify(x) == FP_SUBNORMAL; }

nlohmann::json run_subnormal_case(int iterations) {
  nlohmann::json j;
  Rng rng(3);
  // A product whose left operand is subnormal: every multiply reads a subnormal (DAZ's case).
  const int n = 512;
  Mat a = random_matrix(rng, n, n) * 1e-39f;  // subnormal: |x| < 1.18e-38
  const Mat b = random_matrix(rng, n, n);
  Mat c(n, n);
  // The paper's encoder GRU (27 -> 1024, 200 steps, batch 16), backward from a final-state
  // gradient of a typical size; the gradient shrinks step by step back in time.
  const int B = 16, T = 200, D = 27, H = 1024;
  nn::Gru<float> gru(D, H);
  gru.initialize(rng);
  const Mat x = random_matrix(rng, T * B, D);
  const Mat h0 = Mat::Zero(B, H);
  const Mat d_final = random_matrix(rng, B, H) * 1e-3f;
  Mat d_x, d_h0;
  for (const bool flush : {false, true}) {
    const nn::ScopedFloatMode float_mode(flush);
    const Timing product = time_it(iterations, [&] { c.noalias() = a * b; });
    const Timing backward = time_it(iterations, [&] {
      gru.forward_sequence(x, h0, B);
      gru.zero_grad();
      gru.backward_from_final(d_final, &d_x, &d_h0);
    });
    j[flush ? "flush" : "no_flush"] = {{"subnormal_product_s", product.mean}, {"encoder_backward_s", backward.mean}};
    if (!flush) {
      // Share of subnormal input-gradient values by steps before the end (d_x row block t*B).
      nlohmann::json by_distance = nlohmann::json::array();
      for (int back = 0; back < T; back += 10) {
        const int t = T - 1 - back;
        long long count = 0;
        for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(B) * D; ++i) {
          count += is_subnormal(d_x.data()[static_cast<Eigen::Index>(t) * B * D + i]);
        }
        by_distance.push_back({{"steps_before_end", back}, {"subnormal_share", static_cast<double>(count) / (B * D)}});
      }
      j["encoder_input_gradient_subnormals"] = by_distance;
      long long grad_subnormal = 0, grad_total = 0;
      for (const Mat* g : {&gru.grads().W_hh, &gru.grads().W_ih}) {
        for (Eigen::Index i = 0; i < g->size(); ++i) grad_subnormal += is_subnormal(g->data()[i]);
        grad_total += g->size();
      }
      j["weight_gradient_subnormal_share"] = static_cast<double>(grad_subnormal) / static_cast<double>(grad_total);
    }
  }
  for (const std::string part : {"subnormal_product", "encoder_backward"}) {
    j["slowdown_" + part] = j["no_flush"][part + "_s"].get<double>() / j["flush"][part + "_s"].get<double>();
  }
  std::cerr << "subnormal: product " << j["slowdown_subnormal_product"].get<double>()
            << "x slower without FTZ/DAZ, encoder backward " << j["slowdown_encoder_backward"].get<double>() << "x\n";
  return j;
}

// ---------------------------------------------------------------------------------------------
// Pipeline cases

double file_mb(const std::string& path) { return static_cast<double>(fs::file_size(path)) / 1e6; }

// The input files are written by their own processes before the cases that read them, so that
// generating them does not count in a case's peak memory.
std::string wav_path(const BenchOptions& o) { return (fs::path(o.work_dir) / "speech.wav").string(); }
std::string long_bvh_path(const BenchOptions& o) { return (fs::path(o.work_dir) / "long.bvh").string(); }

// Options of one synthetic take of `seconds` (out_dir is required by validate(); synthesize_take
// writes nothing).
gesturegru::corpus::SyntheticCorpusOptions one_take(const BenchOptions& o, double seconds) {
  gesturegru::corpus::SyntheticCorpusOptions synthetic;
  synthetic.out_dir = o.work_dir;
  synthetic.takes = 1;
  synthetic.validation_takes = 0;
  synthetic.seconds = seconds;
  return synthetic;
}

// The speech-like WAV of the predict and logmel cases (16-bit PCM mono at 44.1 kHz): a harmonic
// series on a gliding pitch with a syllable-rate envelope, a chirp and noise (audio::make_test_signal).
nlohmann::json write_test_wav(const BenchOptions& o) {
  gesturegru::audio::write_wav(wav_path(o), gesturegru::audio::make_test_signal(o.predict_minutes * 60.0, kSampleRate),
                               kSampleRate);
  return nlohmann::json::object();
}

// The long BVH of the bvh case: a 60 s synthetic take (synthetic skeleton, 45 channels, 59.94 fps)
// repeated to `bvh_frames` frames (the values are what matters for parsing, not continuity).
nlohmann::json write_long_bvh(const BenchOptions& o) {
  namespace motion = gesturegru::motion;
  const motion::BvhMotion take = gesturegru::corpus::synthesize_take(one_take(o, 60), 0).motion;
  motion::BvhMotion long_take;
  long_take.skeleton = take.skeleton;
  long_take.frame_time = take.frame_time;
  long_take.frames.resize(o.bvh_frames, take.frames.cols());
  for (int f = 0; f < o.bvh_frames; ++f) long_take.frames.row(f) = take.frames.row(f % take.num_frames());
  motion::write_bvh(long_bvh_path(o), long_take);
  return nlohmann::json::object();
}

// The synthetic upper-body skeleton has 14 joints (3 root position + 14 * 3 = 45 expmap dims); the
// paper's motion vector has 54. A finger chain below RightHand (the last joint, so that the
// depth-first order holds) with one rotating joint per missing 3 dims gives exactly `motion_dim`.
gesturegru::motion::BvhMotion with_motion_dims(gesturegru::motion::BvhMotion m, int motion_dim) {
  using gesturegru::motion::Channel;
  auto& joints = m.skeleton.joints;
  const int extra = (motion_dim - 3) / 3 - static_cast<int>(joints.size());
  if (joints.empty() || joints.back().name != "RightHand" || extra < 0 || (motion_dim - 3) % 3 != 0) {
    throw RuntimeFailure("the synthetic skeleton (" + std::to_string(joints.size()) + " joints, last '" +
                         (joints.empty() ? std::string() : joints.back().name) +
                         "', expected 'RightHand') cannot be extended to " + std::to_string(motion_dim) + " dims");
  }
  const Eigen::Index old_cols = m.frames.cols();
  m.frames.conservativeResize(Eigen::NoChange, old_cols + 3 * extra);
  for (int k = 0; k < extra; ++k) {
    gesturegru::motion::Joint finger;
    finger.name = "RightHandIndex" + std::to_string(k + 1);
    finger.parent = static_cast<int>(joints.size()) - 1;
    finger.offset = Eigen::Vector3d(-4, 0, 0);
    finger.channels = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
    finger.first_channel = m.skeleton.num_channels();
    finger.has_end_site = k + 1 == extra;
    finger.end_site = Eigen::Vector3d(-3, 0, 0);
    joints.back().has_end_site = false;
    joints.push_back(finger);
    for (Eigen::Index f = 0; f < m.frames.rows(); ++f) {
      const double t = static_cast<double>(f) * m.frame_time;
      for (int a = 0; a < 3; ++a) {
        m.frames(f, finger.first_channel + a) = 10.0 * std::sin(2.0 * M_PI * (0.3 + 0.1 * a + 0.05 * k) * t + a + k);
      }
    }
  }
  return m;
}

// A paper-size shallow speech-to-motion model (Seq2SeqConfig::paper, random weights) with what
// predict needs around it, built as load_trained_model would from a checkpoint: the default config
// (50 fps, 27 log-mel bands), an expmap representation of the synthetic skeleton (54 dims) and
// normalisers fitted on 20 s of synthetic motion and speech-like audio.
gesturegru::train::TrainedModel make_paper_model(const BenchOptions& o) {
  namespace corpus = gesturegru::corpus;
  gesturegru::train::TrainedModel tm;
  tm.path = "(bench: random-initialised paper-size model)";
  tm.model_config = nn::Seq2SeqConfig::paper(nn::Arrangement::kSpeechShallow);
  const std::string reference = (fs::path(o.work_dir) / "reference.bvh").string();
  gesturegru::motion::write_bvh(reference,
      with_motion_dims(corpus::synthesize_take(one_take(o, 20), 0).motion, tm.model_config.motion_dim));
  tm.representation = gesturegru::motion::create_representation(reference, tm.config.motion);
  tm.motion_normalizer = corpus::Normalizer::fit_matrix(tm.representation->load(reference, tm.config.corpus.fps));
  const gesturegru::audio::LogMelExtractor extractor(tm.config.audio, kSampleRate);
  tm.audio_normalizer =
      corpus::Normalizer::fit_matrix(extractor.compute(gesturegru::audio::make_test_signal(20.0, kSampleRate, 2)));
  if (tm.motion_normalizer.model_dim() != tm.model_config.motion_dim ||
      tm.audio_normalizer.model_dim() != tm.model_config.input_dim) {
    throw RuntimeFailure("the synthetic data give " + std::to_string(tm.motion_normalizer.model_dim()) +
                         " motion and " + std::to_string(tm.audio_normalizer.model_dim()) +
                         " audio dims, the paper-size model has " + std::to_string(tm.model_config.motion_dim) +
                         " and " + std::to_string(tm.model_config.input_dim));
  }
  tm.config.model = tm.model_config;
  tm.model = std::make_unique<nn::Seq2Seq<float>>(tm.model_config);
  Rng rng(1);
  tm.model->initialize(rng);
  return tm;
}

nlohmann::json run_predict_case(const BenchOptions& o) {
  namespace train = gesturegru::train;
  const std::string wav = wav_path(o);
  train::TrainedModel tm = make_paper_model(o);
  const std::int64_t parameters = tm.model->parameter_count();
  const train::PredictOptions predict_options = tm.config.predict;  // defaults: BVH at 50 fps, hop = To
  train::Predictor predictor(std::move(tm), predict_options, {}, nn::NumericsOptions{o.flush_denormals});

  // End to end, as the predict executable runs after loading the model: one run (a 10-minute file
  // is ~1500 windows, so first-call allocations do not matter and a warm-up would double the time).
  const std::string out_dir = (fs::path(o.work_dir) / "predicted").string();
  std::ostringstream log;
  train::PredictReport report;
  const double end_to_end = time_once([&] { report = predictor.run({wav}, out_dir, log, /*quiet=*/true); });
  if (report.succeeded() != 1 || report.files.size() != 1) {
    throw RuntimeFailure("predict on '" + wav + "' failed: " +
                         (report.files.empty() ? log.str() : report.files[0].error));
  }
  const train::PredictedFile& done = report.files[0];
  const double end_to_end_peak = peak_rss_mb();  // model set-up and run(), before the parts below

  // The parts, one run each, in the order run() does them.
  gesturegru::audio::AudioClip clip;
  const double read_s = time_once([&] { clip = gesturegru::audio::read_audio(wav); });
  gesturegru::audio::FeatureMatrix features;
  const double logmel_s = time_once([&] { features = predictor.features(clip); });
  gesturegru::motion::FrameMatrix frames;
  const double model_s = time_once([&] { frames = predictor.predict(features, wav); });
  const std::string bvh = (fs::path(o.work_dir) / "model-part.bvh").string();
  const double write_s = time_once([&] { predictor.write(frames, bvh, wav); });

  const double audio_s = clip.duration_seconds();
  nlohmann::json j = {
      {"audio_seconds", audio_s}, {"sample_rate", clip.sample_rate}, {"wav_mb", file_mb(wav)},
      {"parameters", parameters}, {"hop", predictor.hop()}, {"model_frames", done.model_frames},
      {"windows", done.windows}, {"bvh_mb", file_mb(done.output)}, {"end_to_end_s", end_to_end},
      {"end_to_end_rtf", audio_s / end_to_end}, {"end_to_end_peak_rss_mb", end_to_end_peak},
      {"read_audio_s", read_s}, {"logmel_s", logmel_s}, {"model_s", model_s}, {"model_rtf", audio_s / model_s},
      {"write_bvh_s", write_s}};
  j.update(gesturegru::train::model_section_json(predictor.model().model_config));
  std::cerr << "predict: " << audio_s << " s of audio end to end in " << end_to_end << " s ("
            << audio_s / end_to_end << "x real time); model part " << model_s << " s (" << audio_s / model_s
            << "x), read " << read_s << " s, log-mel " << logmel_s << " s, BVH write " << write_s << " s\n";

  // The same with predict.arithmetic = bfloat16 (the same random weights), where the CPU has it:
  // its times and how far its motion is from the float motion above.
  nlohmann::json bf = {{"available", nn::cpu_has_bfloat16_arithmetic()}};
  if (nn::cpu_has_bfloat16_arithmetic()) {
    train::PredictOptions bf_options = predict_options;
    bf_options.arithmetic = nn::to_string(nn::GruArithmetic::kBfloat16);
    train::Predictor bf_predictor(make_paper_model(o), bf_options, {}, nn::NumericsOptions{o.flush_denormals});
    train::PredictReport bf_report;
    const double bf_end_to_end = time_once([&] { bf_report = bf_predictor.run({wav}, out_dir, log, /*quiet=*/true); });
    if (bf_report.succeeded() != 1) throw RuntimeFailure("bfloat16 predict on '" + wav + "' failed: " + log.str());
    gesturegru::motion::FrameMatrix bf_frames;
    const double bf_model_s = time_once([&] { bf_frames = bf_predictor.predict(features, wav); });
    // Largest difference per kind of column over the first window (from the same seed pose): the
    // random weights' chained windows drift without bound, so the whole take says nothing here
    // (docs/predict.md has the figures of a trained model over whole takes).
    const auto& columns = predictor.model().representation->column_names();
    const Eigen::Index first = std::min<Eigen::Index>(frames.rows(), predictor.model().model_config.decoder_steps);
    double rotation = 0, position = 0;
    for (Eigen::Index c = 0; c < frames.cols(); ++c) {
      const double d = (bf_frames.col(c).head(first) - frames.col(c).head(first)).cwiseAbs().maxCoeff();
      double& worst = columns[static_cast<std::size_t>(c)].find("position") != std::string::npos ? position : rotation;
      worst = std::max(worst, d);
    }
    bf.update({{"end_to_end_s", bf_end_to_end}, {"end_to_end_rtf", audio_s / bf_end_to_end},
               {"model_s", bf_model_s}, {"model_rtf", audio_s / bf_model_s},
               {"end_to_end_speedup", end_to_end / bf_end_to_end}, {"model_speedup", model_s / bf_model_s},
               {"first_window_max_rotation_difference_rad", rotation},
               {"first_window_max_position_difference", position}});
    std::cerr << "predict bfloat16: end to end " << bf_end_to_end << " s (" << end_to_end / bf_end_to_end
              << "x float), model part " << bf_model_s << " s (" << model_s / bf_model_s
              << "x); largest difference to float in the first window: rotation " << rotation << " rad, root position " << position << "\n";
  }
  j["bfloat16"] = bf;
  return j;
}

// Discards what is written (the stream case formats BVH lines as predict --stream does).
struct NullBuffer : std::streambuf {
  int overflow(int c) override { return c; }
  std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
};

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

// "compute_ms_p50", "compute_ms_p99" and "compute_ms_mean" of the windows' compute seconds.
nlohmann::json compute_ms(const std::vector<double>& compute) {
  return {{"compute_ms_p50", 1e3 * quantile(compute, 0.5)},
          {"compute_ms_p99", 1e3 * quantile(compute, 0.99)},
          {"compute_ms_mean",
           compute.empty() ? 0.0 : 1e3 * std::accumulate(compute.begin(), compute.end(), 0.0) / compute.size()}};
}

constexpr std::size_t kPiece = 441;  // 10 ms of the stream case's 44.1 kHz signal

nlohmann::json run_stream_case(const BenchOptions& o) {
  namespace train = gesturegru::train;
  using Clock = std::chrono::steady_clock;
  nlohmann::json j;
  j["load_average_before"] = load_average();
  train::TrainedModel tm = make_paper_model(o);
  train::PredictOptions options = tm.config.predict;
  train::Predictor predictor(std::move(tm), options, {}, nn::NumericsOptions{o.flush_denormals});
  NullBuffer null_buffer;
  std::ostream null_out(&null_buffer);
  const double fps = predictor.model_fps();

  // 1. Compute per window over the long signal, fed as fast as the model takes it (hop 20).
  {
    const std::vector<float> signal = gesturegru::audio::make_test_signal(o.predict_minutes * 60.0, kSampleRate);
    train::StreamPredictor stream(predictor, kSampleRate);
    train::MotionStreamWriter writer(null_out, "bench", "bvh", predictor.model());
    std::vector<double> compute;
    compute.reserve(static_cast<std::size_t>(o.predict_minutes * 60 * fps / predictor.hop()) + 2);
    stream.on_window = [&](const train::StreamWindow& w) { compute.push_back(w.compute_seconds); };
    const auto start = Clock::now();
    for (std::size_t done = 0; done < signal.size(); done += kPiece) {
      stream.push(signal.data() + done, std::min(kPiece, signal.size() - done), writer);
    }
    stream.finish(writer);
    const double total = std::chrono::duration<double>(Clock::now() - start).count();
    const double hop_s = predictor.hop() / fps;
    j.update({{"latency_stream_seconds", static_cast<double>(signal.size()) / kSampleRate},
              {"hop", predictor.hop()}, {"windows", stream.windows_run()}, {"frames", stream.frames_written()},
              {"total_s", total}, {"rtf", static_cast<double>(signal.size()) / kSampleRate / total},
              {"compute_ms_max", 1e3 * quantile(compute, 1.0)},
              {"compute_share_of_hop_p50", quantile(compute, 0.5) / hop_s},
              {"compute_share_of_hop_p99", quantile(compute, 0.99) / hop_s}});
    j.update(compute_ms(compute));
    std::cerr << "stream: " << stream.windows_run() << " windows, compute per window p50 "
              << j["compute_ms_p50"].get<double>() << " ms, p99 " << j["compute_ms_p99"].get<double>() << " ms\n";
  }

  // 2. Real-time pace, per hop: lag from a frame's time in the audio to the frame being written.
  const std::vector<float> signal = gesturegru::audio::make_test_signal(o.stream_seconds, kSampleRate, 3);
  j["paced_stream_seconds"] = o.stream_seconds;
  j["sample_rate"] = kSampleRate;
  nlohmann::json hops = nlohmann::json::array();
  for (const std::string join : {"crossfade", "newest"})
  for (int hop : {20, 10, 5}) {
    train::PredictOptions hop_options = options;
    hop_options.hop = hop;
    hop_options.join = join;
    train::Predictor hop_predictor(make_paper_model(o), hop_options, {}, nn::NumericsOptions{o.flush_denormals});
    train::StreamPredictor stream(hop_predictor, kSampleRate);
    train::MotionStreamWriter writer(null_out, "bench", "bvh", hop_predictor.model());
    std::vector<double> lag, compute;
    lag.reserve(static_cast<std::size_t>(o.stream_seconds * fps) + 2);
    compute.reserve(static_cast<std::size_t>(o.stream_seconds * fps / hop) + 2);
    Clock::time_point t0;
    double first_frame = -1;
    stream.on_window = [&](const train::StreamWindow& w) {
      compute.push_back(w.compute_seconds);
      const double written = std::chrono::duration<double>(w.written - t0).count();
      if (w.frames > 0 && w.first_frame == 0) first_frame = written;
      // A live source delivers the sample at time t at t0 + t.
      for (long long f = w.first_frame; f < w.first_frame + w.frames; ++f) lag.push_back(written - f / fps);
    };
    t0 = Clock::now();
    for (std::size_t done = 0, piece = 0; done < signal.size(); done += kPiece, ++piece) {
      // Piece p holds samples up to (p + 1) 10 ms: it is delivered then.
      std::this_thread::sleep_until(t0 + std::chrono::microseconds(static_cast<long long>(10000 * (piece + 1))));
      stream.push(signal.data() + done, std::min(kPiece, signal.size() - done), writer);
    }
    stream.finish(writer);
    // The target: every frame written within the hop plus 100 ms of its time.
    const double bound = hop / fps + 0.1;
    const double within =
        lag.empty() ? 0.0 : static_cast<double>(std::count_if(lag.begin(), lag.end(), [&](double l) { return l <= bound; })) /
                                static_cast<double>(lag.size());
    nlohmann::json h = {
        {"join", join}, {"join_blend", hop_options.join_blend}, {"hop", hop}, {"windows", stream.windows_run()},
        {"first_frame_delay_ms", 1e3 * first_frame}, {"lag_ms_min", 1e3 * quantile(lag, 0.0)},
        {"lag_ms_p50", 1e3 * quantile(lag, 0.5)}, {"lag_ms_p99", 1e3 * quantile(lag, 0.99)},
        {"lag_ms_max", 1e3 * quantile(lag, 1.0)}, {"lag_within_hop_plus_100ms", within},
        {"wall_s", std::chrono::duration<double>(Clock::now() - t0).count()}};
    h.update(compute_ms(compute));
    std::cerr << "stream: " << join << " hop " << hop << ": first frame after " << h["first_frame_delay_ms"].get<double>()
              << " ms, lag p50 " << h["lag_ms_p50"].get<double>() << " ms, max " << h["lag_ms_max"].get<double>()
              << " ms, compute p50 " << h["compute_ms_p50"].get<double>() << " ms\n";
    hops.push_back(h);
  }
  j["paced"] = hops;
  j["load_average_after"] = load_average();
  j["peak_rss_mb"] = peak_rss_mb();
  return j;
}

nlohmann::json run_logmel_case(const BenchOptions& o) {
  const std::string wav = wav_path(o);
  gesturegru::audio::AudioClip clip;
  const Timing read = time_it(
      o.iterations, [&] { clip = gesturegru::audio::read_audio(wav); }, [&] { clip = {}; });
  const gesturegru::audio::LogMelExtractor extractor(gesturegru::audio::LogMelOptions{}, clip.sample_rate);
  gesturegru::audio::FeatureMatrix features;
  const Timing compute = time_it(o.iterations, [&] { features = extractor.compute(clip.samples); });
  const double audio_s = clip.duration_seconds();
  const nlohmann::json j = {
      {"audio_seconds", audio_s}, {"sample_rate", clip.sample_rate}, {"wav_mb", file_mb(wav)},
      {"frames", features.rows()}, {"bands", features.cols()}, {"read_audio_s", read.mean},
      {"read_audio_rtf", audio_s / read.mean}, {"compute_s", compute.mean}, {"compute_s_best", compute.best},
      {"compute_rtf", audio_s / compute.mean}};
  std::cerr << "logmel: " << audio_s << " s of audio: read " << read.mean << " s (" << audio_s / read.mean
            << "x), compute " << compute.mean << " s (" << audio_s / compute.mean << "x real time)\n";
  return j;
}

nlohmann::json run_bvh_case(const BenchOptions& o) {
  namespace motion = gesturegru::motion;
  const std::string path = long_bvh_path(o);
  const double mb = file_mb(path);
  motion::BvhMotion read;
  const Timing parse = time_it(o.iterations, [&] { read = motion::read_bvh(path); }, [&] { read = {}; });
  if (read.num_frames() != o.bvh_frames) {
    throw RuntimeFailure("'" + path + "' read back " + std::to_string(read.num_frames()) + " frames, wrote " +
                         std::to_string(o.bvh_frames));
  }
  // Every joint, absolute root position: the default representation; the file is its own reference.
  const motion::ExpmapRepresentation representation(read, motion::RepresentationOptions{}, path);
  motion::FrameMatrix encoded;
  const Timing encode = time_it(o.iterations, [&] { encoded = representation.encode(read, 50.0, path); });
  const nlohmann::json j = {
      {"frames", o.bvh_frames}, {"channels", read.frames.cols()}, {"fps", read.fps()}, {"mb", mb},
      {"read_s", parse.mean}, {"read_s_best", parse.best}, {"read_mb_per_s", mb / parse.mean},
      {"read_frames_per_s", o.bvh_frames / parse.mean}, {"encode_s", encode.mean},
      {"encode_frames_per_s", o.bvh_frames / encode.mean}, {"encoded_frames", encoded.rows()},
      {"encoded_dims", encoded.cols()}};
  std::cerr << "bvh: " << o.bvh_frames << " frames, " << mb << " MB: read_bvh " << parse.mean << " s ("
            << mb / parse.mean << " MB/s, " << o.bvh_frames / parse.mean << " frames/s), expmap encode "
            << encode.mean << " s\n";
  return j;
}

// render: a 60 s synthetic take at 50 fps and its speech WAV (written first, not timed) drawn as
// render-motion does (read the BVH, forward kinematics, Cairo, libx264 + AAC, mux) at 640x480.
nlohmann::json run_render_case(const BenchOptions& o) {
  gesturegru::corpus::SyntheticCorpusOptions synthetic = one_take(o, 60);
  synthetic.motion_fps = 50;
  const auto take = gesturegru::corpus::synthesize_take(synthetic, 0);
  const std::string dir = o.work_dir, bvh = dir + "/render.bvh", wav = dir + "/render.wav", mp4 = dir + "/render.mp4";
  gesturegru::motion::write_bvh(bvh, take.motion);
  gesturegru::audio::write_wav(wav, take.audio, synthetic.sample_rate);
  gesturegru::render::RenderOptions options;  // 640x480, the take's 50 fps
  options.audio = wav;
  av_log_set_level(AV_LOG_ERROR);  // this case's own process: no encoder statistics
  std::ostringstream log;
  gesturegru::render::RenderResult r;
  const double seconds = time_once([&] {
    r = gesturegru::render::render({gesturegru::render::load_figure(bvh)}, options, mp4, log);
  });
  const nlohmann::json j = {
      {"frames", r.frames}, {"fps", r.fps}, {"size", std::to_string(r.width) + "x" + std::to_string(r.height)},
      {"video_s", r.seconds}, {"render_s", seconds}, {"real_time_factor", r.seconds / seconds},
      {"mp4_mb", file_mb(mp4)}};
  std::cerr << "render: " << r.seconds << " s of 50 fps motion + speech to a 640x480 MP4 in " << seconds << " s ("
            << r.seconds / seconds << "x real time)\n";
  return j;
}

// ---------------------------------------------------------------------------------------------
// Process per case

void write_all(int fd, const std::string& text) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;  // the parent reports the truncated JSON
    done += static_cast<std::size_t>(n);
  }
}

// Runs `work` in a forked child and returns its JSON with the child's "peak_rss_mb" added.
// RuntimeFailure naming the case when it throws, crashes or is killed (e.g. out of memory).
nlohmann::json run_in_child(const std::string& name, const std::function<nlohmann::json()>& work) {
  int fds[2];
  if (::pipe(fds) != 0) throw RuntimeFailure("pipe() for case '" + name + "': " + std::strerror(errno));
  std::cout.flush();
  std::cerr.flush();
  const pid_t pid = ::fork();
  if (pid < 0) throw RuntimeFailure("fork() for case '" + name + "': " + std::strerror(errno));
  if (pid == 0) {
    ::close(fds[0]);
    nlohmann::json j;
    int code = 0;
    try {
      j = work();
      j["peak_rss_mb"] = peak_rss_mb();
    } catch (const std::exception& e) {
      j = {{"error", e.what()}};
      code = std::max(1, gesturegru::exit_code(e));
    }
    write_all(fds[1], j.dump());
    ::close(fds[1]);
    std::cerr.flush();
    ::_exit(code);  // no static destructors of the parent's state in the child
  }
  ::close(fds[1]);
  const std::string text = read_all(fds[0]);
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(status)) {
    throw RuntimeFailure("case '" + name + "' was killed by signal " + std::to_string(WTERMSIG(status)) +
                         (WTERMSIG(status) == SIGKILL ? " (out of memory?)" : ""));
  }
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    throw RuntimeFailure("case '" + name + "' exited with code " + std::to_string(WEXITSTATUS(status)) +
                         " without a result");
  }
  if (j.contains("error")) throw RuntimeFailure("case '" + name + "': " + j["error"].get<std::string>());
  return j;
}

// The "model name" line of /proc/cpuinfo (Linux), or "unknown".
std::string cpu_model_name() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(" \t", colon + 1));
    }
  }
  return "unknown";
}

// A fresh folder under `parent`, removed with everything in it when the run ends.
struct WorkDir {
  std::string path;
  explicit WorkDir(const std::string& parent) : path((fs::path(parent) / "gesturegru-bench-XXXXXX").string()) {
    if (!::mkdtemp(path.data())) {
      throw gesturegru::ConfigError("--temp-dir '" + parent + "': cannot create a folder in it: " + std::strerror(errno));
    }
  }
  ~WorkDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  WorkDir(const WorkDir&) = delete;
  WorkDir& operator=(const WorkDir&) = delete;
};

}  // namespace

int main(int argc, char** argv) {
  gesturegru::train::CommandLine cli("bench",
                                     "Times the GRU seq2seq model at the paper's shapes and the speech-to-motion "
                                     "pipeline. The config keys listed below are not used here.",
                                     nlohmann::json::object(), /*training_flags=*/false);
  CLI::App& app = cli.app();
  BenchOptions o;
  int threads = 0;
  std::vector<std::string> only, skip;
  std::string out, temp_dir;
  const std::vector<std::string> names = {"shallow", "pretrain", "deep", "predict", "logmel", "bvh", "subnormal", "render", "stream", "ranks"};
  app.add_option("--iterations", o.iterations, "Timed iterations per measurement (after one warm-up)")
      ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Threads for the matrix products (0 = all cores)");
  std::string listed;
  for (const auto& name : names) listed += (listed.empty() ? "" : ", ") + name;
  app.add_option("--only", only, "Run only these cases (comma-separated): " + listed)
      ->delimiter(',')
      ->check(CLI::IsMember(names));
  app.add_option("--skip", skip, "Leave out these cases (comma-separated)")->delimiter(',')->check(CLI::IsMember(names));
  app.add_option("--predict-minutes", o.predict_minutes, "Length of the predict / logmel WAV in minutes")
      ->check(CLI::Range(0.01, 600.0));
  app.add_option("--bvh-frames", o.bvh_frames, "Frames of the long BVH of the bvh case")->check(CLI::Range(1, 10000000));
  app.add_option("--stream-seconds", o.stream_seconds, "Length of each real-time-paced stream of the stream case")
      ->check(CLI::Range(1.0, 3600.0));
  app.add_option("--temp-dir", temp_dir, "Folder for the temporary WAV / BVH files (default: the system's)");
  app.add_option("--out", out, "Also write the JSON to this file");
  bool no_flush = false;
  app.add_flag("--no-flush-denormals", no_flush,
               "Model and predict cases without FTZ + DAZ (nn.flush_denormals false; the subnormal case times both)");
  int rank_threads = 1, rank_batch = 16;
  app.add_option("--rank-threads", rank_threads, "Threads of each rank in the ranks case")->check(CLI::Range(1, 1024));
  app.add_option("--rank-batch", rank_batch, "Global batch of the ranks case")->check(CLI::Range(1, 100000));
  bool ranks_worker = false;
  app.add_flag("--ranks-worker", ranks_worker, "(internal) one rank of the ranks case, started by mpirun")->group("");
  try {
    if (auto code = cli.parse(argc, argv)) return *code;
  } catch (const std::exception& e) {
    std::cerr << "bench: error: " << e.what() << "\n";
    return gesturegru::exit_code(e);
  }
  if (ranks_worker) {
    try {
      gesturegru::train::MpiRuntime mpi(&argc, &argv);
      nn::set_num_threads(rank_threads);
      const nlohmann::json j = run_rank_step(mpi.world(), rank_batch, o.iterations, !no_flush);
      if (mpi.world().rank() == 0) std::cout << j.dump() << "\n";
      return 0;
    } catch (const std::exception& e) {
      std::cerr << "bench --ranks-worker: " << e.what() << "\n";
      return gesturegru::exit_code(e);
    }
  }
  auto selected = [&](const std::string& name) {
    return (only.empty() || std::count(only.begin(), only.end(), name) > 0) &&
           std::count(skip.begin(), skip.end(), name) == 0;
  };
  try {
    nn::set_num_threads(threads);
    const WorkDir work(temp_dir.empty() ? fs::temp_directory_path().string() : temp_dir);
    o.work_dir = work.path;
    o.flush_denormals = !no_flush;
    nlohmann::json result = {
        {"implementation", "gesturegru-eigen"}, {"threads", nn::num_threads()}, {"cpu", cpu_model_name()},
        {"kernel_level", nn::kernel_level()}, {"kernels", nn::kernel_level_summary()},
        {"float_mode", {{"supported", nn::float_mode_supported()}, {"flush_denormals", o.flush_denormals}}}};
    result["sgemm_gflops"] = run_in_child("sgemm", [] { return nlohmann::json{{"gflops", sgemm_gflops(2048)}}; })["gflops"];
    double peak = 0;
    const std::vector<std::pair<std::string, nn::Arrangement>> model_cases = {
        {"shallow", nn::Arrangement::kSpeechShallow},
        {"pretrain", nn::Arrangement::kMotionPretrain},
        {"deep", nn::Arrangement::kSpeechDeep}};
    result["cases"] = nlohmann::json::object();
    for (const auto& [name, arrangement] : model_cases) {
      if (!selected(name)) continue;
      result["cases"][name] = run_in_child(name, [&, n = name, a = arrangement] { return run_model_case(n, a, o.iterations, o.flush_denormals); });
      peak = std::max(peak, result["cases"][name]["peak_rss_mb"].get<double>());
    }
    const std::vector<std::pair<std::string, std::function<nlohmann::json()>>> pipeline_cases = {
        {"predict", [&] { return run_predict_case(o); }},
        {"logmel", [&] { return run_logmel_case(o); }},
        {"bvh", [&] { return run_bvh_case(o); }},
        {"render", [&] { return run_render_case(o); }},
        {"stream", [&] { return run_stream_case(o); }}};
    if (selected("predict") || selected("logmel")) run_in_child("write WAV", [&] { return write_test_wav(o); });
    if (selected("bvh")) run_in_child("write BVH", [&] { return write_long_bvh(o); });
    for (const auto& [name, work_fn] : pipeline_cases) {
      if (!selected(name)) continue;
      result[name] = run_in_child(name, work_fn);
      peak = std::max(peak, result[name]["peak_rss_mb"].get<double>());
    }
    if (selected("subnormal")) {
      result["subnormal"] = run_in_child("subnormal", [&] { return run_subnormal_case(o.iterations); });
    }
    if (selected("ranks")) {
      nlohmann::json ranks;
      const std::string load_before = load_average();
      auto one_rank = [&](const std::string& name, int batch) {
        return run_in_child(name, [&] {
          nn::set_num_threads(rank_threads);
          gesturegru::train::SingleProcess single;
          return run_rank_step(single, batch, o.iterations, o.flush_denormals);
        });
      };
      ranks["one"] = one_rank("ranks-1", rank_batch);
      ranks["one_batch2"] = one_rank("ranks-1-batch-2", 2);
      ranks["two"] = run_ranks_under_mpirun(2, rank_batch, o.iterations, rank_threads, o.flush_denormals);
      ranks["two_tcp_loopback"] =
          run_ranks_under_mpirun(2, rank_batch, o.iterations, rank_threads, o.flush_denormals, "tcp");
      if (rank_batch == 16) {
        const nlohmann::json& one = ranks["one"];
        ranks["scaling_model"] =
            scaling_model(one["compute_s_best"].get<double>(), ranks["one_batch2"]["compute_s_best"].get<double>(),
                          one["allreduce_bytes"].get<double>(), one["allreduce_bytes_decoder"].get<double>(),
                          one["encoder_backward_s"].get<double>() / one["compute_s_per_iter"].get<double>());
      }
      if (ranks["two"].contains("s_per_iter")) {
        ranks["speedup_two_over_one"] = ranks["one"]["s_per_iter"].get<double>() / ranks["two"]["s_per_iter"].get<double>();
        std::cerr << "ranks: 1 rank " << ranks["one"]["s_per_iter"] << " s/iter, 2 ranks " << ranks["two"]["s_per_iter"]
                  << " s/iter (allreduce of " << ranks["two"]["allreduce_bytes"] << " bytes: "
                  << ranks["two"]["allreduce_in_step_s"] << " s in the step, " << ranks["two"]["allreduce_alone_s"]
                  << " s alone)\n";
        for (const char* transport : {"two", "two_tcp_loopback"}) {
          const nlohmann::json& t = ranks[transport];
          if (!t.contains("overlap")) continue;
          std::cerr << "ranks: " << transport << " with overlap " << t["overlap"]["s_per_iter"] << " s/iter, "
                    << t["overlap"]["allreduce_in_step_s"] << " s of the sum after the backward pass ("
                    << t["allreduce_in_step_s"] << " s without overlap)\n";
        }
      }
      ranks["load_average_before"] = load_before;
      ranks["load_average_after"] = load_average();
      result["ranks"] = ranks;
    }
    // The largest case's own peak (each case runs in its own process).
    result["peak_rss_mb"] = peak;
    const std::string text = result.dump(2) + "\n";
    std::cout << text;
    if (!out.empty()) gesturegru::write_file_atomically(out, text);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench: " << e.what() << "\n";
    return gesturegru::exit_code(e);
  }
}
