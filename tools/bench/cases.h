// The bench's cases, each returning its JSON (keys: docs/nn.md, "Benchmark"). Model cases:
// model_cases.cpp; the ranks case: ranks_case.cpp; the speech-to-motion pipeline: pipeline_cases.cpp.
#pragma once

#include "gesturegru/nn/seq2seq.h"

#include <nlohmann/json.hpp>

#include <string>

namespace gesturegru::parallel {
class Communicator;
}

namespace gesturegru::bench {

struct BenchOptions {
  int iterations = 5;            // timed runs per measurement (after one warm-up)
  double predict_minutes = 10;   // length of the predict / logmel WAV (the 10-minute file)
  int bvh_frames = 100000;       // frames of the long BVH (~28 min at 59.94 fps)
  std::string work_dir;          // temporary files of this run
  bool flush_denormals = true;   // FTZ + DAZ in the model and predict cases, as the library does
  double stream_seconds = 60;    // length of each real-time-paced stream of the stream case
  int rank_threads = 1;          // threads of each rank in the ranks case
  int rank_batch = 16;           // global batch of the ranks case
};

// Best-of-3 rate of a square single-precision product through the model's GEMM kernel at the
// chosen level (the machine's practical peak for this build), as {"gflops": ...}.
nlohmann::json run_sgemm_case(int n);

// One training iteration, inference at batch 16 and 1 of the paper-size model of `arrangement`.
nlohmann::json run_model_case(const std::string& name, nn::Arrangement arrangement, int iterations, bool flush);

// A subnormal product and the encoder's backward pass, without and with FTZ + DAZ.
nlohmann::json run_subnormal_case(int iterations);

// One rank's part of a data-parallel step (also the --ranks-worker under mpirun).
nlohmann::json run_rank_step(parallel::Communicator& comm, int global_batch, int iterations, bool flush);

// One rank, one rank at batch 2, two ranks under mpirun (shared memory, TCP loopback) and the
// scaling model; each in processes of its own (the parent forks and starts them).
nlohmann::json run_ranks_case(const BenchOptions& o);

// The inputs of the pipeline cases, written by their own processes before the cases that read
// them, so that generating them does not count in a case's peak memory.
nlohmann::json write_test_wav(const BenchOptions& o);   // read by predict and logmel
nlohmann::json write_long_bvh(const BenchOptions& o);   // read by bvh

nlohmann::json run_predict_case(const BenchOptions& o);
nlohmann::json run_logmel_case(const BenchOptions& o);
nlohmann::json run_bvh_case(const BenchOptions& o);
nlohmann::json run_render_case(const BenchOptions& o);
nlohmann::json run_stream_case(const BenchOptions& o);

}  // namespace gesturegru::bench
