#include "gesturegru/parallel/distributed.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <thread>
#include <utility>

#ifdef GESTUREGRU_WITH_MPI
#include <mpi.h>
#endif

namespace gesturegru::parallel {

namespace {

bool env_set(const char* name) {
  const char* value = std::getenv(name);
  return value && *value;
}

bool launched_by_mpi() { return env_set("OMPI_COMM_WORLD_SIZE") || env_set("PMIX_RANK") || env_set("PMI_RANK"); }

#ifdef GESTUREGRU_WITH_MPI

// MPI_COMM_WORLD (a duplicate, so that no other user's messages mix with ours). MPI reports its
// own errors fatally (MPI_ERRORS_ARE_FATAL): a dead peer ends the job instead of hanging it.
// The non-blocking sums in flight (requests_) are started, tested and completed under mutex_, by
// the caller's thread and, with background progress on, by progress_ (MPI_THREAD_MULTIPLE).
class MpiCommunicator final : public Communicator {
 public:
  explicit MpiCommunicator(bool thread_multiple) : thread_multiple_(thread_multiple) {
    MPI_Comm_dup(MPI_COMM_WORLD, &comm_);
    MPI_Comm_rank(comm_, &rank_);
    MPI_Comm_size(comm_, &size_);
  }
  ~MpiCommunicator() override {
    set_background_progress(false);
    MPI_Comm_free(&comm_);
  }

  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void allreduce_sum(float* data, std::size_t count) override { sum(data, count, MPI_FLOAT); }
  void allreduce_sum(double* data, std::size_t count) override { sum(data, count, MPI_DOUBLE); }
  void start_allreduce_sum(float* data, std::size_t count) override { start(data, count, MPI_FLOAT); }

  void wait_all() override {
    std::unique_lock<std::mutex> lock(mutex_);
    if (requests_.empty()) return;
    if (timeout_ <= 0) {
      MPI_Waitall(static_cast<int>(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE);
      requests_.clear();
      return;
    }
    // Polls as MPI_Waitall does, with a deadline (the progress thread may complete them too).
    using Clock = std::chrono::steady_clock;
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_);
    for (long polls = 0;; ++polls) {
      if (test_all()) break;
      if (polls % 1024 == 0 && Clock::now() > deadline) {
        throw RuntimeFailure("the other ranks did not complete the gradient sum within " +
                             std::to_string(timeout_) + " s (a rank hangs or was stopped; config key "
                             "train.rank_timeout_seconds); ending the job");
      }
      lock.unlock();
      std::this_thread::yield();
      lock.lock();
    }
  }
  void set_timeout(double seconds) override { timeout_ = seconds; }

  // Without MPI_THREAD_MULTIPLE from the MPI library, the sums advance in wait_all() only.
  void set_background_progress(bool on) override {
    if (on == progress_.joinable() || (on && !thread_multiple_)) return;
    if (on) {
      stop_ = false;
      progress_ = std::thread([this] { progress_loop(); });
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    progress_.join();
  }

  void broadcast(std::string& text) override {
    unsigned long long length = text.size();
    MPI_Bcast(&length, 1, MPI_UNSIGNED_LONG_LONG, 0, comm_);
    text.resize(length);
    bcast_bytes(text.data(), text.size());
  }

  std::vector<std::string> allgather(const std::string& text) override {
    std::vector<unsigned long long> lengths(static_cast<std::size_t>(size_));
    unsigned long long mine = text.size();
    MPI_Allgather(&mine, 1, MPI_UNSIGNED_LONG_LONG, lengths.data(), 1, MPI_UNSIGNED_LONG_LONG, comm_);
    std::vector<std::string> out(static_cast<std::size_t>(size_));
    // One broadcast per rank keeps the counts within int for any text size.
    for (int r = 0; r < size_; ++r) {
      std::string& s = out[static_cast<std::size_t>(r)];
      s = r == rank_ ? text : std::string(lengths[static_cast<std::size_t>(r)], '\0');
      bcast_bytes(s.data(), s.size(), r);
    }
    return out;
  }

  void barrier() override { MPI_Barrier(comm_); }
  void abort(int code) override { MPI_Abort(MPI_COMM_WORLD, code); }
  std::string name() const override { return "rank " + std::to_string(rank_) + " of " + std::to_string(size_); }

 private:
  static constexpr std::size_t kMaxCount = 1u << 30;

  static constexpr auto kPollInterval = std::chrono::microseconds(50);

  // Under mutex_: whether every sum in flight has completed (then none is left).
  bool test_all() {
    int done = 0;
    MPI_Testall(static_cast<int>(requests_.size()), requests_.data(), &done, MPI_STATUSES_IGNORE);
    if (done) requests_.clear();
    return done != 0;
  }

  // The progress thread: tests the sums in flight every kPollInterval (each test moves the
  // transfers on), sleeps while there are none.
  void progress_loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_) {
      if (requests_.empty()) {
        wake_.wait(lock);
        continue;
      }
      test_all();
      lock.unlock();
      std::this_thread::sleep_for(kPollInterval);
      lock.lock();
    }
  }

  // f(p, n) over pieces of at most kMaxCount elements: MPI counts are ints. Buckets are far below
  // 2^31 elements (train.allreduce_bucket_mb); larger buffers are split.
  template <class T, class F>
  static void in_pieces(T* data, std::size_t count, F f) {
    while (count > 0) {
      const int n = static_cast<int>(std::min<std::size_t>(count, kMaxCount));
      f(data, n);
      data += n;
      count -= static_cast<std::size_t>(n);
    }
  }

  template <class T>
  void sum(T* data, std::size_t count, MPI_Datatype type) {
    if (timeout_ > 0) {
      // Completes together with the buckets already in flight (one deadline for the step's sums).
      start(data, count, type);
      wait_all();
      return;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    in_pieces(data, count, [&](T* p, int n) { MPI_Allreduce(MPI_IN_PLACE, p, n, type, MPI_SUM, comm_); });
  }

  template <class T>
  void start(T* data, std::size_t count, MPI_Datatype type) {
    std::lock_guard<std::mutex> lock(mutex_);
    in_pieces(data, count, [&](T* p, int n) {
      requests_.emplace_back();
      MPI_Iallreduce(MPI_IN_PLACE, p, n, type, MPI_SUM, comm_, &requests_.back());
    });
    wake_.notify_one();
  }

  void bcast_bytes(char* data, std::size_t size, int root = 0) {
    in_pieces(data, size, [&](char* p, int n) { MPI_Bcast(p, n, MPI_CHAR, root, comm_); });
  }

  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, size_ = 1;
  double timeout_ = 0;
  const bool thread_multiple_;
  std::mutex mutex_;
  std::condition_variable wake_;  // a sum was started, or stop_
  bool stop_ = false;
  std::vector<MPI_Request> requests_;
  std::thread progress_;
};

#endif

}  // namespace

void throw_on_all_ranks(int code, const std::string& message) {
  switch (code) {
    case static_cast<int>(ExitCode::kUsage): throw AllRanksError<ConfigError>(message);
    case static_cast<int>(ExitCode::kBadData): throw AllRanksError<DataError>(message);
    case static_cast<int>(ExitCode::kInterrupted): throw AllRanksError<Interrupted>(message);
    default: throw AllRanksError<RuntimeFailure>(message);
  }
}

void run_together(Communicator& comm, const std::function<void()>& phase) {
  if (comm.size() == 1) {
    phase();
    return;
  }
  std::string mine;  // "<exit code> <message>" of this rank's error, "" when it succeeded
  try {
    phase();
  } catch (const std::exception& e) {
    mine = std::to_string(exit_code(e)) + " " + e.what();
  }
  const std::vector<std::string> all = comm.allgather(mine);
  for (int r = 0; r < comm.size(); ++r) {
    const std::string& text = all[static_cast<std::size_t>(r)];
    if (text.empty()) continue;
    const std::size_t space = text.find(' ');
    throw_on_all_ranks(std::stoi(text.substr(0, space)),
                       "rank " + std::to_string(r) + " of " + std::to_string(comm.size()) + ": " + text.substr(space + 1));
  }
}

GradientSum::GradientSum(const std::vector<nn::NamedTensor<float>>& tensors, double bucket_mb) {
  const double bucket_floats = bucket_mb * 1e6 / sizeof(float);
  for (auto t = tensors.rbegin(); t != tensors.rend(); ++t) {  // backward order: the last layer's first
    if (buckets_.empty() || buckets_.back().module != t->module ||
        static_cast<double>(buckets_.back().buffer.size()) >= bucket_floats) {
      buckets_.emplace_back();
      buckets_.back().module = t->module;
    }
    buckets_.back().tensors.push_back(*t);
    buckets_.back().buffer.resize(buckets_.back().buffer.size() + static_cast<std::size_t>(t->size()));
  }
}

void GradientSum::start(Communicator& comm, Bucket& bucket) {
  float* p = bucket.buffer.data();
  for (const auto& t : bucket.tensors) p = std::copy(t.data, t.data + t.size(), p);
  comm.start_allreduce_sum(bucket.buffer.data(), bucket.buffer.size());
  bucket.started = true;
}

void GradientSum::start_module(Communicator& comm, const std::string& module) {
  for (Bucket& bucket : buckets_) {
    if (!bucket.started && bucket.module == module) start(comm, bucket);
  }
}

void GradientSum::finish(Communicator& comm, double* scalars, std::size_t count) {
  for (Bucket& bucket : buckets_) {
    if (!bucket.started) start(comm, bucket);
  }
  comm.allreduce_sum(scalars, count);
  comm.wait_all();
  for (Bucket& bucket : buckets_) {
    const float* p = bucket.buffer.data();
    for (const auto& t : bucket.tensors) {
      std::copy(p, p + t.size(), t.data);
      p += t.size();
    }
    bucket.started = false;
  }
}

std::size_t GradientSum::bytes(const std::string& module) const {
  std::size_t floats = 0;
  for (const Bucket& b : buckets_) floats += module.empty() || b.module == module ? b.buffer.size() : 0;
  return floats * sizeof(float);
}

bool mpi_available() {
#ifdef GESTUREGRU_WITH_MPI
  return true;
#else
  return false;
#endif
}

MpiRuntime::MpiRuntime([[maybe_unused]] int* argc, [[maybe_unused]] char*** argv) {
  if (!launched_by_mpi()) {
    world_ = std::make_unique<SingleProcess>();
    return;
  }
#ifdef GESTUREGRU_WITH_MPI
  // The main thread calls MPI (the OpenMP workers compute between the calls), and the
  // communicator's progress thread tests the sums in flight while the main thread computes.
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_MULTIPLE, &provided);
  initialised_ = true;
  world_ = std::make_unique<MpiCommunicator>(provided >= MPI_THREAD_MULTIPLE);
#else
  world_ = std::make_unique<SingleProcess>();
  throw RuntimeFailure(
      "started by an MPI launcher (mpirun / srun), but this build has no MPI: every process would train alone "
      "into the same run folder; rebuild with -DGESTUREGRU_MPI=ON (Debian: libopenmpi-dev) or run one process");
#endif
}

MpiRuntime::~MpiRuntime() {
#ifdef GESTUREGRU_WITH_MPI
  if (initialised_) {
    world_.reset();
    MPI_Finalize();
  }
#endif
}

bool launcher_rank(int& rank, int& size) {
  for (const auto& [r, n] : {std::pair{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"}, std::pair{"PMI_RANK", "PMI_SIZE"}}) {
    if (env_set(r) && env_set(n)) {
      rank = std::atoi(std::getenv(r));
      size = std::atoi(std::getenv(n));
      if (size >= 1 && rank >= 0 && rank < size) return true;
    }
  }
  return false;
}

Share share_of(std::size_t count, int index, int shares) {
  const auto n = static_cast<std::size_t>(shares), i = static_cast<std::size_t>(index);
  const std::size_t base = count / n, extra = count % n;
  Share s;
  s.begin = i * base + std::min(i, extra);
  s.end = s.begin + base + (i < extra ? 1 : 0);
  return s;
}

}  // namespace gesturegru::parallel
