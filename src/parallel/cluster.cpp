// The MPI back-end of Cluster (include/deltatune/parallel/cluster.hpp): Open MPI when the build found it
// (DELTATUNE_HAVE_MPI), else a single process. Only the main thread calls MPI (MPI_THREAD_FUNNELED).
#include <deltatune/parallel/cluster.hpp>

#include <cstdlib>
#include <fmt/format.h>
#include <limits>
#include <stdexcept>

#ifdef DELTATUNE_HAVE_MPI
#include <mpi.h>
#endif

namespace deltatune {

bool Cluster::launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

#ifdef DELTATUNE_HAVE_MPI

namespace {
void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) {
    char text[MPI_MAX_ERROR_STRING];
    int len = 0;
    MPI_Error_string(rc, text, &len);
    throw std::runtime_error(fmt::format("MPI: {} failed: {}", what, std::string(text, static_cast<std::size_t>(len))));
  }
}
}  // namespace

std::unique_ptr<Cluster> Cluster::join(int* argc, char*** argv) {
  auto c = std::make_unique<Cluster>();
  if (!launched_by_mpi()) return c;
  int provided = 0;
  check(MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  c->mpi_ = true;
  // Errors come back as return codes (and become exceptions) instead of aborting the job unannounced.
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  check(MPI_Comm_rank(MPI_COMM_WORLD, &c->rank_), "MPI_Comm_rank");
  check(MPI_Comm_size(MPI_COMM_WORLD, &c->size_), "MPI_Comm_size");
  return c;
}

Cluster::~Cluster() {
  if (mpi_) MPI_Finalize();
}

std::vector<std::string> Cluster::allgather(const std::string& mine) const {
  if (!mpi_ || size_ == 1) return {mine};
  if (mine.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw std::runtime_error("MPI: a rank's share of results exceeds 2 GiB");
  const int n = static_cast<int>(mine.size());
  std::vector<int> counts(static_cast<std::size_t>(size_)), displs(static_cast<std::size_t>(size_));
  check(MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD), "MPI_Allgather");
  long total = 0;
  for (int r = 0; r < size_; ++r) {
    displs[static_cast<std::size_t>(r)] = static_cast<int>(total);
    total += counts[static_cast<std::size_t>(r)];
  }
  if (total > std::numeric_limits<int>::max()) throw std::runtime_error("MPI: one batch's results exceed 2 GiB");
  std::string all(static_cast<std::size_t>(total), '\0');
  check(MPI_Allgatherv(mine.data(), n, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, MPI_COMM_WORLD),
        "MPI_Allgatherv");
  std::vector<std::string> out;
  for (int r = 0; r < size_; ++r)
    out.push_back(all.substr(static_cast<std::size_t>(displs[static_cast<std::size_t>(r)]),
                             static_cast<std::size_t>(counts[static_cast<std::size_t>(r)])));
  return out;
}

void Cluster::abort(int code) const {
  if (mpi_) MPI_Abort(MPI_COMM_WORLD, code);
}

std::int64_t Cluster::from_leader(std::int64_t value) const {
  if (!mpi_ || size_ == 1) return value;
  check(MPI_Bcast(&value, 1, MPI_INT64_T, 0, MPI_COMM_WORLD), "MPI_Bcast");
  return value;
}

#else  // one process

std::unique_ptr<Cluster> Cluster::join(int*, char***) {
  if (launched_by_mpi())
    throw std::runtime_error("started by an MPI launcher, but this deltatune was built without MPI: install "
                             "libopenmpi-dev and rebuild (scripts/bootstrap), or run it without mpirun");
  return std::make_unique<Cluster>();
}

Cluster::~Cluster() = default;
std::vector<std::string> Cluster::allgather(const std::string& mine) const { return {mine}; }
std::int64_t Cluster::from_leader(std::int64_t value) const { return value; }
void Cluster::abort(int) const {}

#endif

}  // namespace deltatune
