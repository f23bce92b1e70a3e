// The ranks case: the data-parallel step of train.distributed on one and two ranks (under
// mpirun: shared memory and TCP over loopback) and the scaling model built on them.
#include "cases.h"
#include "harness.h"

#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/loss.h"
#include "gesturegru/nn/optimizer.h"
#include "gesturegru/nn/kernel_level.h"
#include "gesturegru/parallel/distributed.h"
#include "gesturegru/util/error.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

namespace gesturegru::bench {

namespace fs = std::filesystem;

namespace {

// One timing mode's sums over the timed steps: [0] plain, [1] overlapped.
struct StepTimes {
  double compute = 0, exchange = 0, total = 0, best_compute = 1e30, encoder_backward = 0;
};

// The exchange alone, summed over `iterations`: every rank starts it together (after a barrier),
// nothing to wait for.
double exchange_alone(parallel::Communicator& comm, parallel::GradientSum& sum, int iterations) {
  double alone = 0;
  for (int i = 0; i <= iterations; ++i) {
    double dummy = 0;
    comm.barrier();
    const double t0 = now();
    sum.finish(comm, &dummy, 1);
    if (i > 0) alone += now() - t0;
  }
  return alone;
}

// The means over the iterations and the ranks, with the sizes of the step.
nlohmann::json rank_step_json(parallel::Communicator& comm, const parallel::GradientSum& sum, const StepTimes (&times)[2],
                              double alone, int iterations, int global_batch, int B, std::int64_t parameters) {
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
      {"threads_per_rank", nn::num_threads()}, {"parameters", parameters},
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

}  // namespace

// One rank's part of the step: this rank's share of `global_batch` windows through the paper's
// shallow model, the gradient sum over the ranks (parallel::GradientSum, 4 MB buckets as
// train.allreduce_bucket_mb), the clipped SGD step; timed without and with the overlap of
// train.allreduce_overlap (the decoder's buckets started from the backward pass, while the
// encoder's backward runs, with the communicator's progress thread), the two alternating step by
// step so that both see the same load. Rank 0's JSON has the means over the ranks.
nlohmann::json run_rank_step(parallel::Communicator& comm, int global_batch, int iterations, bool flush) {
  const nn::ScopedFloatMode float_mode(flush);
  const nn::Seq2SeqConfig config = nn::Seq2SeqConfig::paper(nn::Arrangement::kSpeechShallow);
  nn::Seq2Seq<float> model(config);
  Rng init(1);
  model.initialize(init);
  const auto share = parallel::share_of(static_cast<std::size_t>(global_batch), comm.rank(), comm.size());
  const int B = static_cast<int>(share.end - share.begin);
  Rng rng(100 + static_cast<std::uint64_t>(comm.rank()));
  const Mat input = random_matrix(rng, B * config.encoder_steps, config.input_dim);
  const Mat pose = random_matrix(rng, B, config.motion_dim);
  const Mat target = random_matrix(rng, B * config.decoder_steps, config.motion_dim);
  nn::OptimizerOptions options;
  nn::Optimizer<float> optimizer(options, model.parameters(), model.gradients());
  parallel::GradientSum sum(model.gradients(), 4.0);
  // The seconds from the decoder's gradients being complete to the end of the backward pass (the
  // encoder's backward: the time the decoder's sum can hide in).
  double decoder_done = 0;
  bool overlap = false;  // each module's sum started as soon as its gradients are complete
  const std::function<void(const std::string&)> module_done = [&](const std::string& module) {
    if (module == "decoder") decoder_done = now();
    if (overlap) sum.start_module(comm, module);
  };
  Mat d_pred;
  StepTimes times[2];  // [0] plain, [1] overlapped
  for (int i = 0; i <= 2 * iterations + 1; ++i) {  // i < 2: warm-up of each mode
    const int mode = i % 2;
    StepTimes& m = times[mode];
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
  const double alone = exchange_alone(comm, sum, iterations);
  return rank_step_json(comm, sum, times, alone, iterations, global_batch, B, model.parameter_count());
}

namespace {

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
  if (!parallel::mpi_available()) return {{"skipped", "the build has no MPI (GESTUREGRU_MPI)"}};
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

}  // namespace

nlohmann::json run_ranks_case(const BenchOptions& o) {
  const int rank_threads = o.rank_threads, rank_batch = o.rank_batch;
  nlohmann::json ranks;
  const std::string load_before = load_average();
  auto one_rank = [&](const std::string& name, int batch) {
    return run_in_child(name, [&] {
      nn::set_num_threads(rank_threads);
      parallel::SingleProcess single;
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
  return ranks;
}

}  // namespace gesturegru::bench
