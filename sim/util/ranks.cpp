#include "sim/util/ranks.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <limits>
#include <thread>
#include <stdexcept>

#ifdef CROWDGAIL_MPI
#include <mpi.h>
#endif

namespace cg::ranks {
namespace {

bool started = false;  // MPI_Init_thread was called by a Session
bool alone = false;    // inside an Alone scope

bool launched() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
    if (std::getenv(v) != nullptr) return true;
  return false;
}

#ifdef CROWDGAIL_MPI
bool collective() { return started && !alone; }

/// Waits for a non-blocking collective, sleeping between tests: a rank that finished its
/// share early then leaves the cores to the ranks still working (MPI's blocking calls
/// poll at full speed, which on shared or oversubscribed cores slows the others down).
void wait(MPI_Request& request) {
  for (int done = 0;;) {
    MPI_Test(&request, &done, MPI_STATUS_IGNORE);
    if (done) return;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
}
#endif

}  // namespace

Session::Session([[maybe_unused]] int& argc, [[maybe_unused]] char**& argv) {
#ifdef CROWDGAIL_MPI
  if (!launched()) return;
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_ARE_FATAL);
  started = true;
#else
  (void)launched;
#endif
}

Session::~Session() {
#ifdef CROWDGAIL_MPI
  if (started) MPI_Finalize();
  started = false;
#endif
}

bool active() { return started; }

#ifdef CROWDGAIL_MPI
namespace {
/// MPI_Comm_rank or MPI_Comm_size of the job, or `alone` outside one (or in an Alone scope).
int ask(int (*query)(MPI_Comm, int*), int alone) {
  if (!collective()) return alone;
  int v = alone;
  query(MPI_COMM_WORLD, &v);
  return v;
}
}  // namespace

int rank() { return ask(MPI_Comm_rank, 0); }
int size() { return ask(MPI_Comm_size, 1); }
#else
int rank() { return 0; }
int size() { return 1; }
#endif

Range share(std::size_t n, int r) {
  const auto p = static_cast<std::size_t>(size()), k = static_cast<std::size_t>(r);
  return {k * n / p, (k + 1) * n / p};
}

std::vector<std::string> gather(const std::string& mine, Deliver to) {
#ifdef CROWDGAIL_MPI
  if (collective()) {
    // Every rank learns every part's size, so all of them agree on the 2 GiB check.
    const long long limit = std::numeric_limits<int>::max();
    const int p = size(), n = static_cast<int>(std::min<std::size_t>(mine.size(), static_cast<std::size_t>(limit)));
    std::vector<int> counts(static_cast<std::size_t>(p)), offsets(static_cast<std::size_t>(p));
    MPI_Request request;
    MPI_Iallgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD, &request);
    wait(request);
    long long total = 0;
    for (int k = 0; k < p; ++k) {
      offsets[static_cast<std::size_t>(k)] = static_cast<int>(std::min(total, limit));
      total += counts[static_cast<std::size_t>(k)];
      if (counts[static_cast<std::size_t>(k)] == limit || total > limit)
        throw std::runtime_error("MPI: the results to gather exceed 2 GiB; give fewer items per run");
    }
    const bool receives = to == Deliver::Everyone || rank() == 0;
    std::string all(receives ? static_cast<std::size_t>(total) : 0, '\0');
    if (to == Deliver::Everyone)
      MPI_Iallgatherv(mine.data(), n, MPI_BYTE, all.data(), counts.data(), offsets.data(), MPI_BYTE, MPI_COMM_WORLD,
                      &request);
    else
      MPI_Igatherv(mine.data(), n, MPI_BYTE, all.data(), counts.data(), offsets.data(), MPI_BYTE, 0, MPI_COMM_WORLD,
                   &request);
    wait(request);
    std::vector<std::string> parts;
    for (int k = 0; receives && k < p; ++k)
      parts.push_back(all.substr(static_cast<std::size_t>(offsets[static_cast<std::size_t>(k)]),
                                 static_cast<std::size_t>(counts[static_cast<std::size_t>(k)])));
    return parts;
  }
#endif
  (void)to;
  return {mine};
}

void barrier() {
#ifdef CROWDGAIL_MPI
  if (collective()) {
    MPI_Request request;
    MPI_Ibarrier(MPI_COMM_WORLD, &request);
    wait(request);
  }
#endif
}

Alone::Alone() : was_alone_(alone) { alone = true; }
Alone::~Alone() { alone = was_alone_; }

void abort_all(int code) {
#ifdef CROWDGAIL_MPI
  if (started) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

}  // namespace cg::ranks
