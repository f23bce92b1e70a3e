// bench: times the toolkit at the paper's shapes and prints JSON. Its cases, their keys and the
// options: docs/nn.md ("Benchmark"). The harness (a forked process per case): harness.h; the
// cases: cases.h; here the command line and the table of cases.
//
// Every case runs in its own forked process, so that its "peak_rss_mb" (getrusage ru_maxrss of that
// process) is its own and not the high-water mark of the cases before it. The parent does no
// numerical work (no OpenMP thread pool exists when it forks: GNU libgomp does not survive a fork).
#include "cases.h"
#include "harness.h"

#include "gesturegru/nn/float_mode.h"
#include "gesturegru/nn/kernel_level.h"
#include "gesturegru/config/cli.h"
#include "gesturegru/parallel/distributed.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

namespace nn = gesturegru::nn;
namespace bench = gesturegru::bench;

namespace {

// A file that cases read, written in a process of its own before the first case that reads it.
enum class Input { kNone, kTestWav, kLongBvh };

struct BenchCase {
  const char* name;
  bool under_cases;   // its JSON goes to "cases".<name> (the model cases), else to <name>
  Input input;
  bool in_peak;       // its "peak_rss_mb" counts in the run's "peak_rss_mb"
  bool own_process;   // run_in_child runs it; else it starts its processes itself (ranks)
  std::function<nlohmann::json(const bench::BenchOptions&)> run;
};

// The cases, in the order they run (and --only / --skip list them).
std::vector<BenchCase> bench_cases() {
  auto model = [](const char* name, nn::Arrangement arrangement) {
    return BenchCase{name, true, Input::kNone, true, true, [name, arrangement](const bench::BenchOptions& o) {
                       return bench::run_model_case(name, arrangement, o.iterations, o.flush_denormals);
                     }};
  };
  return {model("shallow", nn::Arrangement::kSpeechShallow),
          model("pretrain", nn::Arrangement::kMotionPretrain),
          model("deep", nn::Arrangement::kSpeechDeep),
          {"predict", false, Input::kTestWav, true, true, bench::run_predict_case},
          {"logmel", false, Input::kTestWav, true, true, bench::run_logmel_case},
          {"bvh", false, Input::kLongBvh, true, true, bench::run_bvh_case},
          {"subnormal", false, Input::kNone, false, true,
           [](const bench::BenchOptions& o) { return bench::run_subnormal_case(o.iterations); }},
          {"render", false, Input::kNone, true, true, bench::run_render_case},
          {"stream", false, Input::kNone, true, true, bench::run_stream_case},
          {"ranks", false, Input::kNone, false, false, bench::run_ranks_case}};
}

// Writes `input` (in a process of its own) unless it is written already.
void write_input(Input input, const bench::BenchOptions& o, std::vector<Input>* written) {
  if (input == Input::kNone || std::count(written->begin(), written->end(), input) > 0) return;
  if (input == Input::kTestWav) bench::run_in_child("write WAV", [&] { return bench::write_test_wav(o); });
  if (input == Input::kLongBvh) bench::run_in_child("write BVH", [&] { return bench::write_long_bvh(o); });
  written->push_back(input);
}

// The run's JSON: the machine, the sgemm rate, then each selected case in the table's order.
nlohmann::json run_cases(const std::vector<BenchCase>& cases, const std::function<bool(const std::string&)>& selected,
                         const bench::BenchOptions& o) {
  nlohmann::json result = {
      {"implementation", "gesturegru-eigen"}, {"threads", nn::num_threads()}, {"cpu", bench::cpu_model_name()},
      {"kernel_level", nn::kernel_level()}, {"kernels", nn::kernel_level_summary()},
      {"float_mode", {{"supported", nn::float_mode_supported()}, {"flush_denormals", o.flush_denormals}}}};
  result["sgemm_gflops"] = bench::run_in_child("sgemm", [] { return bench::run_sgemm_case(2048); })["gflops"];
  result["cases"] = nlohmann::json::object();
  double peak = 0;
  std::vector<Input> written;
  for (const BenchCase& c : cases) {
    if (!selected(c.name)) continue;
    write_input(c.input, o, &written);
    nlohmann::json j = c.own_process ? bench::run_in_child(c.name, [&] { return c.run(o); }) : c.run(o);
    if (c.in_peak) peak = std::max(peak, j["peak_rss_mb"].get<double>());
    (c.under_cases ? result["cases"][c.name] : result[c.name]) = std::move(j);
  }
  // The largest case's own peak (each case runs in its own process).
  result["peak_rss_mb"] = peak;
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  gesturegru::config::CommandLine cli("bench",
                                     "Times the GRU seq2seq model at the paper's shapes and the speech-to-motion "
                                     "pipeline. The config keys listed below are not used here.",
                                     nlohmann::json::object(), /*training_flags=*/false);
  CLI::App& app = cli.app();
  bench::BenchOptions o;
  int threads = 0;
  std::vector<std::string> only, skip;
  std::string out, temp_dir;
  const std::vector<BenchCase> cases = bench_cases();
  std::vector<std::string> names;
  for (const BenchCase& c : cases) names.push_back(c.name);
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
  app.add_option("--rank-threads", o.rank_threads, "Threads of each rank in the ranks case")->check(CLI::Range(1, 1024));
  app.add_option("--rank-batch", o.rank_batch, "Global batch of the ranks case")->check(CLI::Range(1, 100000));
  bool ranks_worker = false;
  app.add_flag("--ranks-worker", ranks_worker, "(internal) one rank of the ranks case, started by mpirun")->group("");
  try {
    if (auto code = cli.parse(argc, argv, std::cout, std::cerr)) return *code;
  } catch (const std::exception& e) {
    std::cerr << "bench: error: " << e.what() << "\n";
    return gesturegru::exit_code(e);
  }
  o.flush_denormals = !no_flush;
  if (ranks_worker) {
    try {
      gesturegru::parallel::MpiRuntime mpi(&argc, &argv);
      nn::set_num_threads(o.rank_threads);
      const nlohmann::json j = bench::run_rank_step(mpi.world(), o.rank_batch, o.iterations, o.flush_denormals);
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
    const bench::WorkDir work(temp_dir.empty() ? std::filesystem::temp_directory_path().string() : temp_dir);
    o.work_dir = work.path();
    const std::string text = run_cases(cases, selected, o).dump(2) + "\n";
    std::cout << text;
    if (!out.empty()) gesturegru::write_file_atomically(out, text);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench: " << e.what() << "\n";
    return gesturegru::exit_code(e);
  }
}
