// The MPI plugin (libbiasreg_mpi.so): the Cluster of an MPI job.  Only the
// first thread of each process calls MPI (MPI_THREAD_FUNNELED).
//
// No exception leaves the plugin: the program links its own C++ runtime, so
// one could not unwind into it.  An MPI failure (or no memory for a message)
// ends the job with one message instead; the run's outputs are not touched.
#include <mpi.h>

#include <cstdio>
#include <deque>
#include <exception>

#include "app/run/cluster.hpp"

namespace biasreg::app {
namespace {

[[noreturn]] void fatal(const char* what) {
  int rank = -1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  std::fprintf(stderr, "biasreg: process %d: MPI: %s failed; the job ends, nothing is written\n",
               rank, what);
  MPI_Abort(MPI_COMM_WORLD, 1);
  std::abort();
}

void check(int code, const char* what) {
  if (code != MPI_SUCCESS) fatal(what);
}

// Runs `body`, ending the job on any exception (bad_alloc, length_error).
template <class Body>
auto guarded(const char* what, Body&& body) noexcept {
  try {
    return body();
  } catch (...) {
    fatal(what);
  }
}

// Messages a process may have in flight before it waits for the oldest to be
// received: the first process, when it falls behind, holds the others back
// instead of letting their copies pile up.
constexpr std::size_t kMaxPending = 8;

class MpiCluster final : public Cluster {
 public:
  MpiCluster() {
    int provided = 0;
    if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS) {
      std::fputs("biasreg: MPI_Init_thread failed\n", stderr);
      std::abort();
    }
    if (provided < MPI_THREAD_FUNNELED) fatal("MPI_Init_thread (MPI_THREAD_FUNNELED)");
    check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "MPI_Comm_rank");
    check(MPI_Comm_size(MPI_COMM_WORLD, &size_), "MPI_Comm_size");
  }
  ~MpiCluster() override {
    for (Pending& p : pending_) MPI_Wait(&p.request, MPI_STATUS_IGNORE);
    MPI_Finalize();
  }
  MpiCluster(const MpiCluster&) = delete;
  MpiCluster& operator=(const MpiCluster&) = delete;

  int rank() const override { return rank_; }
  int size() const override { return size_; }

  void send(int to, int tag, std::span<const double> data) override {
    guarded("sending a message", [&] {
      Pending& p = pending_.emplace_back();
      p.data.assign(data.begin(), data.end());
      check(MPI_Isend(p.data.data(), static_cast<int>(p.data.size()), MPI_DOUBLE, to, tag,
                      MPI_COMM_WORLD, &p.request),
            "MPI_Isend");
      // Free the copies already delivered, oldest first; past the window,
      // wait for the oldest.
      while (!pending_.empty()) {
        int done = 0;
        if (pending_.size() > kMaxPending) {
          check(MPI_Wait(&pending_.front().request, MPI_STATUS_IGNORE), "MPI_Wait");
          done = 1;
        } else {
          check(MPI_Test(&pending_.front().request, &done, MPI_STATUS_IGNORE), "MPI_Test");
        }
        if (done == 0) break;
        pending_.pop_front();
      }
    });
  }

  bool poll(int from, int& tag, std::vector<double>& data) override {
    return guarded("receiving a message", [&] {
      int arrived = 0;
      MPI_Status status;
      check(MPI_Iprobe(from, MPI_ANY_TAG, MPI_COMM_WORLD, &arrived, &status), "MPI_Iprobe");
      if (arrived == 0) return false;
      int count = 0;
      check(MPI_Get_count(&status, MPI_DOUBLE, &count), "MPI_Get_count");
      data.resize(static_cast<std::size_t>(count));
      check(MPI_Recv(data.data(), count, MPI_DOUBLE, from, status.MPI_TAG, MPI_COMM_WORLD,
                     MPI_STATUS_IGNORE),
            "MPI_Recv");
      tag = status.MPI_TAG;
      return true;
    });
  }

  void broadcast(std::vector<double>& data) override {
    guarded("a broadcast", [&] {
      long n = static_cast<long>(data.size());
      check(MPI_Bcast(&n, 1, MPI_LONG, 0, MPI_COMM_WORLD), "MPI_Bcast");
      data.resize(static_cast<std::size_t>(n));
      check(MPI_Bcast(data.data(), static_cast<int>(n), MPI_DOUBLE, 0, MPI_COMM_WORLD),
            "MPI_Bcast");
    });
  }

  void flush() override {
    for (Pending& p : pending_) check(MPI_Wait(&p.request, MPI_STATUS_IGNORE), "MPI_Wait");
    pending_.clear();
  }

 private:
  struct Pending {
    std::vector<double> data;
    MPI_Request request = MPI_REQUEST_NULL;
  };
  int rank_ = 0;
  int size_ = 1;
  std::deque<Pending> pending_;
};

}  // namespace
}  // namespace biasreg::app

extern "C" biasreg::app::Cluster* biasreg_join_mpi() { return new biasreg::app::MpiCluster(); }
