// The MPI plugin (libbiasreg_mpi.so): the Cluster of an MPI job.  Only the
// first thread of each process calls MPI (MPI_THREAD_FUNNELED).
#include <mpi.h>

#include <deque>
#include <stdexcept>

#include "app/cluster.hpp"

namespace biasreg::app {
namespace {

void check(int code, const char* what) {
  if (code != MPI_SUCCESS) throw std::runtime_error(std::string("MPI: ") + what + " failed");
}

class MpiCluster final : public Cluster {
 public:
  MpiCluster() {
    int provided = 0;
    check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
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
    Pending& p = pending_.emplace_back();
    p.data.assign(data.begin(), data.end());
    check(MPI_Isend(p.data.data(), static_cast<int>(p.data.size()), MPI_DOUBLE, to, tag,
                    MPI_COMM_WORLD, &p.request),
          "MPI_Isend");
    // Free the copies already delivered, oldest first.
    while (!pending_.empty()) {
      int done = 0;
      check(MPI_Test(&pending_.front().request, &done, MPI_STATUS_IGNORE), "MPI_Test");
      if (done == 0) break;
      pending_.pop_front();
    }
  }

  bool poll(int from, int& tag, std::vector<double>& data) override {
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
  }

  void broadcast(std::vector<double>& data) override {
    long n = static_cast<long>(data.size());
    check(MPI_Bcast(&n, 1, MPI_LONG, 0, MPI_COMM_WORLD), "MPI_Bcast");
    data.resize(static_cast<std::size_t>(n));
    check(MPI_Bcast(data.data(), static_cast<int>(n), MPI_DOUBLE, 0, MPI_COMM_WORLD), "MPI_Bcast");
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
