// The ranks of a data-parallel job: a small communicator interface the trainer and predict are
// given, so that the library keeps no MPI state of its own. SingleProcess is the job of one (every
// call returns at once, nothing is exchanged); MpiRuntime, owned by an executable's main(), starts
// MPI when the program was launched by mpirun / srun (and the build has GESTUREGRU_MPI) and offers
// MPI_COMM_WORLD as a Communicator.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "gesturegru/nn/tensor.h"
#include "gesturegru/util/error.h"

namespace gesturegru::parallel {

// Its defaults are the job of one process (SingleProcess); MpiCommunicator overrides every call.
class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const { return 0; }
  virtual int size() const { return 1; }

  // Element-wise sum over the ranks, in place; every rank ends with the same values.
  virtual void allreduce_sum(float* /*data*/, std::size_t /*count*/) {}
  virtual void allreduce_sum(double* /*data*/, std::size_t /*count*/) {}
  // The same without blocking: start any number of buckets, then wait_all() completes them. The
  // buffers must stay untouched until then. With a timeout set, allreduce_sum() and wait_all()
  // throw RuntimeFailure when the sum has not completed after that many seconds (a peer hangs).
  virtual void start_allreduce_sum(float* /*data*/, std::size_t /*count*/) {}
  virtual void wait_all() {}
  // Seconds allreduce_sum() and wait_all() wait for the other ranks; 0 (the default): forever.
  virtual void set_timeout(double /*seconds*/) {}
  // Whether started sums proceed while the caller computes. MPI (OpenMPI 4.1 has no progress
  // thread of its own) advances a non-blocking sum only inside MPI calls, so with this on a thread
  // of the communicator polls the sums in flight (MPI_Test every 50 us) until wait_all(); off
  // (the default), they advance in wait_all() only.
  virtual void set_background_progress(bool /*on*/) {}
  // Rank 0's `text` on every rank.
  virtual void broadcast(std::string& /*text*/) {}
  // Every rank's `text`, in rank order, on every rank.
  virtual std::vector<std::string> allgather(const std::string& text) { return {text}; }
  virtual void barrier() {}
  // Ends every rank of the job now with `code` (MPI_Abort). One process: returns, the caller
  // exits with `code` itself.
  virtual void abort(int /*code*/) {}
  // "rank 1 of 4" (empty for a single process): the prefix of a rank's messages.
  virtual std::string name() const { return ""; }
};

class SingleProcess final : public Communicator {};

// The gradient exchange of a data-parallel step: `tensors` (views of the gradients, in parameter
// order) packed into buckets of about `bucket_mb` MB in backward order (last tensor first), a
// bucket never spanning two modules, so that a module's buckets can be started as soon as the
// backward pass has finished that module (start_module, e.g. the decoder's while the encoder's
// backward runs). finish() starts the buckets not started yet, sums a few scalars while they are
// in flight, waits for all and unpacks the sums into the tensors. The buckets, their order and
// the MPI calls are the same whether or not start_module() was used, so the sums are bit-identical.
// Workspaces are allocated once, here.
class GradientSum {
 public:
  GradientSum(const std::vector<nn::NamedTensor<float>>& tensors, double bucket_mb);
  // Packs and starts the sums of `module`'s buckets (none: nothing happens). The module's
  // gradients must stay untouched until finish().
  void start_module(Communicator& comm, const std::string& module);
  // Sums the gradients and `scalars[0..count)` over the ranks of `comm`, in place (without
  // start_module(): every bucket started now, after the backward pass).
  void finish(Communicator& comm, double* scalars, std::size_t count);
  // Gradient bytes each rank sends into the sum per step: of `module`'s buckets, or of all ("").
  std::size_t bytes(const std::string& module = "") const;
  std::size_t buckets() const { return buckets_.size(); }

 private:
  struct Bucket {
    std::string module;
    std::vector<nn::NamedTensor<float>> tensors;
    std::vector<float> buffer;
    bool started = false;
  };
  void start(Communicator& comm, Bucket& bucket);
  std::vector<Bucket> buckets_;
};

// An error every rank throws at the same point of the run (agreed through the communicator:
// a refused start, divergence, an interruption). The executables then end normally with its
// exit code on every rank; any other error on one rank aborts the job (Communicator::abort).
struct AllRanks {
  virtual ~AllRanks() = default;
};
template <class Error>
class AllRanksError : public Error, public AllRanks {
 public:
  using Error::Error;
};

// Throws `message` as the error kind of exit `code` (util/error.h), marked AllRanks.
[[noreturn]] void throw_on_all_ranks(int code, const std::string& message);

// Runs `phase` on every rank. When it throws on any, every rank throws the first failing rank's
// error as AllRanksError ("rank r of N: ..."), so that no rank waits for a peer that gave up.
// One process: runs `phase` (its errors unchanged).
void run_together(Communicator& comm, const std::function<void()>& phase);

// Whether the build has GESTUREGRU_MPI.
bool mpi_available();

// MPI for the lifetime of an executable's main(): MPI_Init_thread when started by an MPI launcher
// (mpirun / mpiexec / srun with PMI or PMIx: OMPI_COMM_WORLD_SIZE, PMIX_RANK or PMI_RANK set) and the
// build has MPI, MPI_Finalize at destruction; otherwise world() is a SingleProcess. A process
// started by a launcher in a build without MPI is refused (RuntimeFailure): it would train alone
// and write the same run folder as its peers.
class MpiRuntime {
 public:
  MpiRuntime(int* argc, char*** argv);
  ~MpiRuntime();
  MpiRuntime(const MpiRuntime&) = delete;
  MpiRuntime& operator=(const MpiRuntime&) = delete;
  Communicator& world() { return *world_; }

 private:
  bool initialised_ = false;
  std::unique_ptr<Communicator> world_;
};

// The rank and size an MPI launcher gave this process, from its environment (OMPI_COMM_WORLD_RANK /
// _SIZE, PMI_RANK / PMI_SIZE), without starting MPI; false when there is none. predict --shard
// uses them.
bool launcher_rank(int& rank, int& size);

// The i-th of n equal shares of `count` items (predict --shard, the per-rank part of a batch):
// items [begin, end), the first count % n shares one item larger.
struct Share {
  std::size_t begin = 0, end = 0;
};
Share share_of(std::size_t count, int index, int shares);

}  // namespace gesturegru::parallel
