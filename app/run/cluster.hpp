// The processes of an MPI job, as the runner needs them: point-to-point
// messages of doubles and one broadcast.  The program does not link MPI: when
// an MPI launcher started it, join_cluster() loads the plugin
// libbiasreg_mpi.so (built when Open MPI is found), so a plain run neither
// loads nor initialises MPI, and a build without MPI runs everything else.
#pragma once

#include <memory>
#include <span>
#include <vector>

namespace biasreg::app {

class Cluster {
 public:
  virtual ~Cluster() = default;  ///< ends this process's part (MPI_Finalize)
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Sends `data` to process `to` and returns at once; the cluster keeps a
  /// copy until it is delivered.  Messages between two processes arrive in
  /// the order they were sent.
  virtual void send(int to, int tag, std::span<const double> data) = 0;
  /// The next message from `from`, if one has arrived (its tag and data).
  virtual bool poll(int from, int& tag, std::vector<double>& data) = 0;
  /// Process 0's `data` to every process; every process calls it.
  virtual void broadcast(std::vector<double>& data) = 0;
  /// Waits until every message this process sent has been delivered.
  virtual void flush() = 0;
};

/// True when the environment says an MPI launcher started this process.
bool launched_by_mpi();

/// The job this process belongs to; null when not launched by MPI.  Throws
/// std::runtime_error when it was but the MPI plugin cannot be loaded.
std::unique_ptr<Cluster> join_cluster();

}  // namespace biasreg::app

/// The plugin's entry point: joins the MPI job (MPI_Init).
extern "C" biasreg::app::Cluster* biasreg_join_mpi();
