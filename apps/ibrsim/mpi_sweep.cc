#include "mpi_sweep.h"

#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include <mpi.h>

#include "studies/sweep.h"

namespace ibrsim {
namespace {

constexpr int kTagRow = 1;    // worker -> 0: the row of a point
constexpr int kTagPoint = 2;  // 0 -> worker: a point to compute, or kStop
constexpr std::int64_t kStop = -2;
// Points a worker holds at once: the next is already in its queue when it finishes one, so it
// never waits for rank 0's poll.
constexpr int kCredit = 2;

std::string receive_row(MPI_Status& status) {
  int count = 0;
  MPI_Get_count(&status, MPI_CHAR, &count);
  std::string text(static_cast<std::size_t>(count), '\0');
  MPI_Recv(text.data(), count, MPI_CHAR, status.MPI_SOURCE, kTagRow, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  return text;
}

class MpiRemote : public SweepRemote {
 public:
  MpiRemote() {
    int size = 1;
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    out_.assign(static_cast<std::size_t>(size), 0);
    stopped_.assign(static_cast<std::size_t>(size), false);
    stopped_[0] = true;  // rank 0 is the writer
  }
  int workers() const override { return static_cast<int>(out_.size()) - 1; }

  void poll(const std::function<long()>& take, std::vector<SweepRow>& rows) override {
    receive(rows, false);
    // Top every worker up to its credit, round-robin, while points may be taken.
    for (int round = 0; round < kCredit; ++round) {
      for (std::size_t w = 1; w < out_.size(); ++w) {
        if (stopped_[w] || out_[w] >= kCredit) continue;
        const long i = take();
        if (i == -1) return;
        if (i == -2) {
          stop_all();
          return;
        }
        send(static_cast<int>(w), static_cast<std::int64_t>(i));
        ++out_[w];
      }
    }
  }

  void finish() override {
    stop_all();
    std::vector<SweepRow> ignored;
    receive(ignored, true);
  }

 private:
  // The rows that arrived; with `all`, waits until no point is out.
  void receive(std::vector<SweepRow>& rows, bool all) {
    for (;;) {
      int out = 0;
      for (int n : out_) out += n;
      if (out == 0) return;
      MPI_Status status;
      int flag = 1;
      if (all)
        MPI_Probe(MPI_ANY_SOURCE, kTagRow, MPI_COMM_WORLD, &status);
      else
        MPI_Iprobe(MPI_ANY_SOURCE, kTagRow, MPI_COMM_WORLD, &flag, &status);
      if (!flag) return;
      rows.push_back(decode_sweep_row(receive_row(status)));
      --out_[static_cast<std::size_t>(status.MPI_SOURCE)];
    }
  }
  // A worker computes what it holds, then stops (messages from one sender arrive in order).
  void stop_all() {
    for (std::size_t w = 1; w < out_.size(); ++w)
      if (!stopped_[w]) {
        send(static_cast<int>(w), kStop);
        stopped_[w] = true;
      }
  }
  void send(int w, std::int64_t i) { MPI_Send(&i, 1, MPI_INT64_T, w, kTagPoint, MPI_COMM_WORLD); }

  std::vector<int> out_;       // points out, per rank
  std::vector<bool> stopped_;  // told to stop
};

}  // namespace

int run_mpi(int argc, char** argv, const std::function<int(int, int)>& body,
            const std::function<int(const std::exception_ptr&)>& on_error) {
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  int code = 0;
  try {
    code = body(rank, size);
  } catch (...) {
    code = on_error(std::current_exception());
    MPI_Abort(MPI_COMM_WORLD, code);
  }
  MPI_Finalize();
  return code;
}

SweepRemote& mpi_remote() {
  static MpiRemote remote;
  return remote;
}

void mpi_sweep_worker(const SweepSpec& spec) {
  for (;;) {
    std::int64_t i = kStop;
    MPI_Recv(&i, 1, MPI_INT64_T, 0, kTagPoint, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (i < 0) return;
    const std::string row = encode_sweep_row(run_sweep_point(spec, static_cast<long>(i)));
    MPI_Send(row.data(), static_cast<int>(row.size()), MPI_CHAR, 0, kTagRow, MPI_COMM_WORLD);
  }
}

}  // namespace ibrsim
