#pragma once
// The processes one command is spread over: the ranks of an MPI job when the program was started by mpirun or
// srun (and built with Open MPI), else this process alone. No MPI type appears here; src/parallel/cluster.cpp is
// the only file that includes mpi.h.
//
// How a command uses it (docs/design.md §13): every rank reads the same input and runs the same deterministic
// search; the simulations of each batch are split across the ranks (run i on rank i mod size) and every rank gets
// every result, in index order, before anything is reduced. The decisions that depend on the clock or on a signal
// (time limit, Ctrl-C) are rank 0's, broadcast. So every rank holds the same state after each batch, and the
// result is bit-identical to a single-process run with the same seed; only rank 0 prints and writes files.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace deltatune {

class Cluster {
 public:
  /// This process alone (rank 0 of 1).
  Cluster() = default;
  /// Joins the MPI job this process was started in (mpirun, srun): MPI is initialised only when the launcher's
  /// environment says so (OMPI_COMM_WORLD_SIZE, PMIX_RANK or PMI_RANK), so a plain run never touches MPI.
  /// Throws std::runtime_error when launched by MPI but built without it, or when MPI fails to start.
  static std::unique_ptr<Cluster> join(int* argc, char*** argv);
  ~Cluster();
  Cluster(const Cluster&) = delete;
  Cluster& operator=(const Cluster&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool leader() const { return rank_ == 0; }
  /// True when the environment says this process was started by an MPI launcher.
  static bool launched_by_mpi();

  /// Every rank's bytes, in rank order, on every rank (a collective: every rank must call it, in the same order).
  std::vector<std::string> allgather(const std::string& mine) const;
  /// Ends every rank of the job with this exit code (MPI_Abort); returns only without MPI.
  void abort(int code) const;
  /// Rank 0's value on every rank (a collective): how the ranks agree on a stop that rank 0's clock or signal decided.
  std::int64_t from_leader(std::int64_t value) const;

 private:
  int rank_ = 0, size_ = 1;
  [[maybe_unused]] bool mpi_ = false;  // MPI initialised by join (unused in a build without MPI)
};

}  // namespace deltatune
