#pragma once
// Processes that run one job together under MPI (OpenMPI's `mpirun`, Slurm's `srun`):
// which rank this process is, which share of n items it runs, and the exchange of the
// results, which every rank then holds in item order. Without MPI (a build without it, or
// a program started without a launcher) there is one rank and every call is local.
//
// Collective calls (gather, barrier) are made by every rank of the current group, in
// the same order, from the thread that created the Session (MPI_THREAD_FUNNELED).
#include <cstddef>
#include <string>
#include <vector>

namespace cg::ranks {

/// Starts MPI for the lifetime of the object when a launcher started the process
/// (OMPI_COMM_WORLD_SIZE, PMIX_RANK or PMI_RANK is set); otherwise does nothing.
class Session {
 public:
  Session(int& argc, char**& argv);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
};

/// True when this build has MPI and a Session started it.
bool active();
/// This process's rank in the current group, 0 .. size() - 1.
int rank();
/// Ranks in the current group (1 without MPI).
int size();
inline bool is_root() { return rank() == 0; }

/// A block [begin, end) of items.
struct Range {
  std::size_t begin = 0, end = 0;
};
/// Rank r's contiguous block of [0, n): [r*n/p, (r+1)*n/p) with p = size().
Range share(std::size_t n, int r);
inline Range share(std::size_t n) { return share(n, rank()); }

/// Who receives what gather() collects.
enum class Deliver { Everyone, Root };
/// Every rank's `mine`, in rank order (collective): on every rank, or (Root) on rank 0 only,
/// the others getting an empty vector. Throws on every rank when the parts exceed 2 GiB.
std::vector<std::string> gather(const std::string& mine, Deliver to = Deliver::Everyone);
/// Waits for every rank of the current group (collective).
void barrier();

/// Within this scope the current group is this process alone: rank() is 0, size() is 1
/// and collectives are local. For independent jobs handed to one rank each.
class Alone {
 public:
  Alone();
  ~Alone();
  Alone(const Alone&) = delete;
  Alone& operator=(const Alone&) = delete;

 private:
  bool was_alone_;
};

/// Ends every process of the job with exit status `code`, after an error on this rank.
[[noreturn]] void abort_all(int code);

}  // namespace cg::ranks
