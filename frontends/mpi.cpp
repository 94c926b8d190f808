#include "frontends/mpi.h"

#include <mpi.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "amort/lattice_source.h"
#include "api/session.h"
#include "api/summary.h"
#include "frontends/cli.h"
#include "frontends/serve.h"
#include "host/cl_runtime.h"
#include "host/error.h"
#include "host/parts.h"
#include "host/table.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"

// How a render runs on N ranks (every step is the same code on every rank):
//   1. Each rank checks the options, maps the file and finds its share: rows [r*R/N, (r+1)*R/N) of an
//      NPY; of a CSV, the records that start in its byte range [r*S/N, (r+1)*S/N) of the body, the
//      cut moved to the next record start. Whether a cut byte is inside a quoted field follows from
//      the number of quotes before it (an exclusive scan of each range's count); the line numbers in
//      messages from the newlines before the share (another scan). A --data pattern of several files
//      (parts/*.csv) gives each rank whole files, about equal bytes each, in order (my_files).
//   2. Each rank reads its records; the ranks agree on what they saw of every column (a reduction of
//      Column::seen: text anywhere makes a string column, as numbers in one part and dates in
//      another do; the origin is the one the whole column's min/max chooses) and read again where
//      that changes their reading. String columns take the sorted union of every part's categories.
//      So every row gets the float32 offset and category code one process reading the file gives it.
//   3. Ranges from the data: a reduction of each plotted column's min/max; then every rank lays out
//      the same scene and renders its rows' 64-bit fixed-point aggregate, which MPI_Reduce sums
//      (MPI_UINT64_T, MPI_SUM: exact, in any order) onto rank 0, with the row counts of the summary.
//   4. Rank 0 shades and writes, through the code a single process uses.
// Failure: each step ends with every rank reporting to rank 0 (its outcome, or the error that names
// its file and line); rank 0 prints the errors and tells every rank to stop, so no rank waits in a
// collective for one that has failed, and rank 0 writes nothing. A rank that does not report within
// AMORTILE_MPI_TIMEOUT seconds (it hangs) is named and the job aborted; one that dies is Open MPI's
// to notice (mpirun ends the job and names it). Every wait on another rank has that deadline.
// Timing (benchmarks, bench/mpi_scaling.py): with AMORTILE_MPI_TIMES=FILE.json rank 0 writes how long
// each step took (on rank 0: a step ends when the slowest rank has reported), each rank's own time in
// it, and the sums of the aggregates (the wait for the slowest rank apart from the reduction), each
// followed, for comparison, by the same reduction again into a scratch buffer, timed apart; and each
// rank's counts (own_counts: a serving rank's frames and bucket sorts, in frames and at rest).

namespace amortile {

namespace {

constexpr int kTagStatus = 7001;
constexpr std::size_t kMaxMessage = 4000;

// A frame's first `count` 64-bit words on the device, mapped into host memory for the sum (no copy
// on a device that shares the host's memory, such as PoCL's: a 1920x1080 frame is 16.6 MB), and
// unmapped when it goes (enqueued: the queue's next commands see what was written); `write` for the
// rank that sums into it.
struct MappedFrame : MappedBuffer<std::uint64_t> {
  MappedFrame(Runtime& rt, const cl::Buffer& u, std::size_t count, bool write)
      : MappedBuffer(rt.queue(), u, count, rt.device_label(), write) {}
};

// An error already reported by rank 0: every rank returns its exit code.
struct RanksFailed {
  int code;
};

struct Outcome {
  int code = kExitOk;
  std::string message;
};

// Runs f, turning what it throws into an outcome, as run_cli turns it into a message.
Outcome attempt(const std::function<void()>& f) {
  try {
    f();
    return {};
  } catch (const InputError& e) {
    return {kExitBadInput, std::string("error: ") + e.what()};
  } catch (const DeviceError& e) {
    return {kExitDevice, std::string("device error: ") + e.what()};
  } catch (const cl::Error& e) {
    return {kExitDevice, std::string("device error: ") + e.what() + " failed with " + cl_error_name(e.err())};
  } catch (const std::bad_alloc&) {
    return {kExitDevice, "error: out of host memory; use a smaller --size or a smaller table"};
  } catch (const std::exception& e) {
    return {kExitDevice, std::string("error: ") + e.what()};
  }
}

// An integer from the environment (tests: AMORTILE_TEST_MPI_*), -1 when unset.
long env_long(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtol(v, nullptr, 10) : -1;
}

class Ranks {
 public:
  Ranks(std::ostream& err) : err_(err) {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    if (const char* p = std::getenv("AMORTILE_MPI_TIMES")) times_path_ = p;
    const char* t = std::getenv("AMORTILE_MPI_TIMEOUT");
    if (t && *t) {
      char* end = nullptr;
      timeout_s_ = std::strtod(t, &end);
      if (*end || !(timeout_s_ > 0)) {
        if (rank_ == 0) err_ << "amortile: error: AMORTILE_MPI_TIMEOUT='" << t << "' is not a number of seconds > 0\n";
        MPI_Abort(MPI_COMM_WORLD, kExitBadInput);
      }
    }
  }
  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }

  // Runs this rank's part of a step, then every rank learns whether every rank succeeded; throws
  // RanksFailed on every rank when one did not (rank 0 has printed why).
  void step(const char* what, const std::function<void()>& f) {
    if (env_long("AMORTILE_TEST_MPI_HANG") == rank_ && std::string(what) == "render") pause();   // a rank that hangs
    const auto t0 = std::chrono::steady_clock::now();
    Outcome o = attempt(f);
    if (timing()) own_s_[what] += since(t0);
    if (o.code != kExitOk && !context.empty()) {
      const std::size_t colon = o.message.find(": ");
      o.message.insert(colon + 2, context);
    }
    agree(what, o);
    if (timing()) step_s_[what] += since(t0);
  }
  // Put before the messages of a failed step ("batch job 2 in 'jobs.json': ").
  std::string context;

  // Waits for a non-blocking operation, at most the timeout; aborts the job naming `what` after it.
  void wait(MPI_Request& request, const std::string& what) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s_);
    for (;;) {
      int done = 0;
      MPI_Test(&request, &done, MPI_STATUS_IGNORE);
      if (done) return;
      if (std::chrono::steady_clock::now() > deadline)
        abort_job("rank " + std::to_string(rank_) + ": " + what + " did not complete in " + seconds() +
                  " (another rank hangs or died)");
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }

  // Collectives with the deadline.
  template <class T>
  void allreduce(T* data, int n, MPI_Datatype type, MPI_Op op, const std::string& what) {
    MPI_Request r;
    MPI_Iallreduce(MPI_IN_PLACE, data, n, type, op, MPI_COMM_WORLD, &r);
    wait(r, what);
  }
  // Each rank's exclusive prefix sum of `value` (0 on rank 0).
  std::uint64_t exscan(std::uint64_t value, const std::string& what) {
    std::uint64_t out = 0;
    MPI_Request r;
    MPI_Iexscan(&value, &out, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD, &r);
    wait(r, what);
    return rank_ == 0 ? 0 : out;
  }
  // Sums `data` over the ranks into rank 0's (in place there), in pieces of at most 2^26 values.
  // A barrier with the deadline first waits for the slowest rank; with every rank there the
  // reduction is then a blocking MPI_Reduce, which cannot wait for a rank that hangs (a rank that
  // dies, mpirun ends the job). A non-blocking one, tested between sleeps of 200 us, took 615 ms
  // for a 1920x1080 aggregate on 2 ranks here; MPI_Reduce 20-27 ms.
  void sum_to_root(std::vector<std::uint64_t>& data, const std::string& what) { sum_to_root(data.data(), data.size(), what); }
  void sum_to_root(std::uint64_t* values, std::size_t count, const std::string& what) {
    MPI_Request r;
    auto t = std::chrono::steady_clock::now();
    MPI_Ibarrier(MPI_COMM_WORLD, &r);
    wait(r, what);
    if (timing()) {
      sums_[what].barrier_s += since(t);
      t = std::chrono::steady_clock::now();
    }
    const std::size_t piece = std::size_t(1) << 26;
    auto each_piece = [&](const std::function<void(std::uint64_t*, int)>& f) {
      for (std::size_t at = 0; at < count; at += piece) f(values + at, (int)std::min(piece, count - at));
    };
    each_piece([&](std::uint64_t* p, int n) {
      MPI_Reduce(root() ? MPI_IN_PLACE : p, p, n, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
    });
    if (!timing()) return;
    Sums& sums = sums_[what];
    sums.seconds += since(t);
    sums.bytes += count * sizeof(std::uint64_t);
    ++sums.count;
    // For comparison: the same reduction again (the first in a process pays for first touches).
    std::vector<std::uint64_t> scratch(root() ? count : 0);
    MPI_Barrier(MPI_COMM_WORLD);
    t = std::chrono::steady_clock::now();
    each_piece([&](std::uint64_t* p, int n) {
      MPI_Reduce(p, root() ? scratch.data() + (p - values) : nullptr, n, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
    });
    sums.again_s += since(t);
  }

  // What the last failed step's ranks said (rank 0), without the "amortile: error: " of the lines printed.
  const std::string& last_failure() const { return last_failure_; }

  bool timing() const { return !times_path_.empty(); }
  // A count of this rank's, written beside its times (own_counts).
  void count(const std::string& what, long n) {
    if (timing()) own_n_[what] += n;
  }
  // With AMORTILE_MPI_TIMES, after a run that succeeded: rank 0 writes the times (a collective).
  void write_times() {
    if (!timing()) return;
    nlohmann::json mine = own_s_;
    std::vector<std::string> all = allgather(mine.dump(), "gathering the times");
    std::vector<std::string> counts = allgather(nlohmann::json(own_n_).dump(), "gathering the counts");
    if (!root()) return;
    nlohmann::json j;
    j["ranks"] = size_;
    j["steps_s"] = step_s_;
    j["own_s"] = nlohmann::json::array();
    for (const std::string& a : all) j["own_s"].push_back(nlohmann::json::parse(a));
    j["own_counts"] = nlohmann::json::array();
    for (const std::string& a : counts) j["own_counts"].push_back(nlohmann::json::parse(a));
    for (const auto& [what, sums] : sums_)
      j["sums"][what] = {{"count", sums.count}, {"bytes", sums.bytes}, {"barrier_s", sums.barrier_s},
                         {"seconds", sums.seconds}, {"again_s", sums.again_s}};
    std::ofstream(times_path_) << j.dump(1) << "\n";
  }
  // Every rank's bytes, in rank order.
  std::vector<std::string> allgather(const std::string& mine, const std::string& what) {
    if (mine.size() > (std::size_t)INT_MAX) throw InputError(what + ": more than 2 GB to exchange");
    std::vector<int> sizes((std::size_t)size_);
    int n = (int)mine.size();
    MPI_Request r;
    MPI_Iallgather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, MPI_COMM_WORLD, &r);
    wait(r, what);
    std::vector<int> offsets((std::size_t)size_);
    long long total = 0;
    for (int i = 0; i < size_; ++i) {
      offsets[(std::size_t)i] = (int)total;
      total += sizes[(std::size_t)i];
    }
    if (total > INT_MAX) throw InputError(what + ": more than 2 GB to exchange");
    std::string all((std::size_t)total, '\0');
    MPI_Iallgatherv(mine.data(), n, MPI_CHAR, all.data(), sizes.data(), offsets.data(), MPI_CHAR, MPI_COMM_WORLD, &r);
    wait(r, what);
    std::vector<std::string> out;
    for (int i = 0; i < size_; ++i) out.push_back(all.substr((std::size_t)offsets[(std::size_t)i], (std::size_t)sizes[(std::size_t)i]));
    return out;
  }

 private:
  std::string seconds() const {
    std::ostringstream o;
    o << timeout_s_ << " s (AMORTILE_MPI_TIMEOUT)";
    return o.str();
  }

  [[noreturn]] void abort_job(const std::string& why) {
    err_ << "amortile: error: " << why << "; aborting the job, nothing was written\n" << std::flush;
    MPI_Abort(MPI_COMM_WORLD, kExitDevice);
    std::_Exit(kExitDevice);
  }

  // Every rank sends its outcome to rank 0, which prints the failures and sends every rank the
  // verdict (the largest exit code). Point to point with a deadline, so that a rank that never
  // arrives is named rather than waited for.
  void agree(const char* what, const Outcome& mine) {
    int verdict = mine.code;
    if (!root()) {
      std::string msg = std::to_string(mine.code) + ":" + mine.message.substr(0, kMaxMessage);
      MPI_Request r;
      MPI_Isend(msg.data(), (int)msg.size(), MPI_CHAR, 0, kTagStatus, MPI_COMM_WORLD, &r);
      wait(r, std::string("reporting the end of step '") + what + "' to rank 0");
    } else {
      std::vector<std::string> bufs((std::size_t)size_, std::string(kMaxMessage + 16, '\0'));
      std::vector<MPI_Request> reqs((std::size_t)size_, MPI_REQUEST_NULL);
      for (int i = 1; i < size_; ++i)
        MPI_Irecv(bufs[(std::size_t)i].data(), (int)bufs[(std::size_t)i].size(), MPI_CHAR, i, kTagStatus,
                  MPI_COMM_WORLD, &reqs[(std::size_t)i]);
      std::vector<Outcome> all((std::size_t)size_);
      all[0] = mine;
      std::vector<char> done((std::size_t)size_, 0);
      done[0] = 1;
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s_);
      int left = size_ - 1;
      while (left > 0) {
        for (int i = 1; i < size_; ++i) {
          if (done[(std::size_t)i]) continue;
          int flag = 0;
          MPI_Status st;
          MPI_Test(&reqs[(std::size_t)i], &flag, &st);
          if (!flag) continue;
          int n = 0;
          MPI_Get_count(&st, MPI_CHAR, &n);
          const std::string text = bufs[(std::size_t)i].substr(0, (std::size_t)n);
          const std::size_t colon = text.find(':');
          all[(std::size_t)i] = {std::atoi(text.substr(0, colon).c_str()), text.substr(colon + 1)};
          done[(std::size_t)i] = 1;
          --left;
        }
        if (left == 0) break;
        if (std::chrono::steady_clock::now() > deadline) {
          std::string missing;
          for (int i = 1; i < size_; ++i)
            if (!done[(std::size_t)i]) missing += (missing.empty() ? "" : ", ") + std::to_string(i);
          print_failures(all, done);
          abort_job(std::string(left > 1 ? "ranks " : "rank ") + missing + " did not finish step '" + what +
                    "' in " + seconds() + ": it hangs or died");
        }
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
      for (const Outcome& o : all) verdict = std::max(verdict, o.code);
      if (verdict != kExitOk) print_failures(all, done);
    }
    MPI_Request r;
    MPI_Ibcast(&verdict, 1, MPI_INT, 0, MPI_COMM_WORLD, &r);
    wait(r, std::string("the verdict of rank 0 on step '") + what + "'");
    if (verdict != kExitOk) throw RanksFailed{verdict};
  }

  // One line per distinct message, naming the ranks that gave it (all of them: said so).
  void print_failures(const std::vector<Outcome>& all, const std::vector<char>& done) {
    last_failure_.clear();
    std::vector<std::pair<std::string, std::vector<int>>> groups;
    for (int i = 0; i < size_; ++i) {
      const Outcome& o = all[(std::size_t)i];
      if (!done[(std::size_t)i] || o.code == kExitOk) continue;
      auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == o.message; });
      if (it == groups.end()) groups.push_back({o.message, {i}});
      else it->second.push_back(i);
    }
    for (const auto& [message, ranks] : groups) {
      // "error: ..." -> "error: rank 1: ..."
      const std::size_t colon = message.find(": ");
      if ((int)ranks.size() == size_) {   // the same on every rank: as one process says it
        err_ << "amortile: " << message << "\n";
        last_failure_ += (last_failure_.empty() ? "" : "; ") + message.substr(colon + 2);
        continue;
      }
      std::string who = ranks.size() == 1 ? "rank " : "ranks ";
      for (std::size_t k = 0; k < ranks.size(); ++k) who += (k ? ", " : "") + std::to_string(ranks[k]);
      err_ << "amortile: " << message.substr(0, colon + 2) << who << " of " << size_ << ": " << message.substr(colon + 2)
           << "\n";
      last_failure_ += (last_failure_.empty() ? "" : "; ") + who + " of " + std::to_string(size_) + ": " +
                       message.substr(colon + 2);
    }
    err_ << std::flush;
  }

  static double since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  }

  std::ostream& err_;
  int rank_ = 0, size_ = 1;
  double timeout_s_ = 600;
  std::string times_path_, last_failure_;
  std::map<std::string, double> step_s_, own_s_;
  std::map<std::string, long> own_n_;
  struct Sums {
    std::uint64_t count = 0, bytes = 0;
    double barrier_s = 0, seconds = 0, again_s = 0;
  };
  std::map<std::string, Sums> sums_;
};

// A stream that drops what it is given (the other ranks' copies of rank 0's messages).
struct NullStream : std::ostream {
  struct Buf : std::streambuf {
    int overflow(int c) override { return c; }
  } buf;
  NullStream() : std::ostream(&buf) {}
};

// ---------------------------------------------------------------------------------------------
// Step 1 and 2: this rank's share of the table, agreed with the others'.

// [r*n/N, (r+1)*n/N) of n, without overflow.
std::pair<std::uint64_t, std::uint64_t> share(std::uint64_t n, int r, int N) {
  auto at = [&](int k) { return (std::uint64_t)((unsigned __int128)n * (unsigned)k / (unsigned)N); };
  return {at(r), at(r + 1)};
}

// The files of a --data pattern: whole files to each rank, in order, file k to the rank whose share of
// the bytes holds the file's middle byte (so ranks get about equal bytes; with fewer files than ranks
// some get none).
std::vector<std::size_t> my_files(const std::vector<std::string>& files, int rank, int ranks) {
  std::vector<std::uint64_t> sizes;
  std::uint64_t total = 0;
  for (const std::string& f : files) {
    struct stat st {};
    if (::stat(f.c_str(), &st) != 0) throw InputError("cannot open '" + f + "': " + std::strerror(errno));
    sizes.push_back((std::uint64_t)st.st_size);
    total += sizes.back();
  }
  std::vector<std::size_t> mine;
  std::uint64_t before = 0;
  for (std::size_t k = 0; k < files.size(); ++k) {
    const unsigned __int128 middle = (unsigned __int128)(before + sizes[k] / 2) * (unsigned)ranks;
    const int owner = total ? (int)std::min<unsigned __int128>(middle / total, (unsigned)ranks - 1)
                            : (int)(k * (std::size_t)ranks / files.size());
    if (owner == rank) mine.push_back(k);
    before += sizes[k];
  }
  return mine;
}

std::shared_ptr<Table> read_share(Ranks& R, const RenderJob& job, std::ostream& err) {
  std::vector<std::string> files;
  std::vector<Part> parts;
  Part reference;   // of a pattern: the first file's columns, which every file must have
  CsvHeader header;
  std::uint64_t quotes = 0, begin = 0, end = 0;
  R.step("open", [&] {
    files = data_files(job.data);
    if (files.size() > 1) {
      for (std::size_t k : my_files(files, R.rank(), R.size())) parts.push_back(whole_file(files[k], job.load));
      reference = whole_file(files[0], job.load, true);
      if (parts.empty()) parts.push_back(reference);   // no rows, the columns
      return;
    }
    Part p;
    p.path = files[0];
    p.bytes = std::make_shared<FileBytes>(p.path);
    const FileBytes& b = *p.bytes;
    if (b.npy()) {
      std::tie(p.begin, p.end) = share(npy_rows(b.data(), b.size(), p.path), R.rank(), R.size());
    } else {
      header = read_csv_header(b.data(), b.size(), p.path, job.load);
      std::tie(begin, end) = share(b.size() - header.body, R.rank(), R.size());
      begin += header.body;
      end += header.body;
      quotes = (std::uint64_t)std::count(b.data() + begin, b.data() + end, '"');
    }
    parts.push_back(std::move(p));
  });
  const bool pattern = files.size() > 1;
  if (!pattern && !parts[0].bytes->npy()) {
    // One CSV: the cuts moved to record starts. Each rank finds its own start and its successor's,
    // the same byte the successor finds.
    Part& p = parts[0];
    const char* data = p.bytes->data();
    const std::size_t size = p.bytes->size();
    const std::uint64_t before = R.exscan(quotes, "counting the quotes before each share");
    const std::size_t start = R.rank() == 0 ? header.body : csv_record_start(data, size, begin, before & 1);
    const std::size_t stop = R.rank() + 1 == R.size() ? size : csv_record_start(data, size, end, (before + quotes) & 1);
    p.begin = start;
    p.end = std::max<std::size_t>(start, stop);
    const std::uint64_t lines = (std::uint64_t)std::count(data + p.begin, data + p.end, '\n');
    p.first_line = header.body_line + R.exscan(lines, "counting the lines before each share");
  }
  R.step("read", [&] {
    if (pattern) read_part(reference, job.load);
    for (Part& p : parts) {
      read_part(p, job.load);
      if (pattern) check_same_columns(p, reference);
    }
  });

  // What every part saw of every column.
  std::vector<ColumnSeen> seen;
  for (const Part& p : parts) merge_seen(seen, seen_of(p.table));
  const std::size_t ncols = seen.size();
  std::vector<int> flags(4 * ncols);   // text, numbers, times, not all float32 (MAX)
  std::vector<double> span(2 * ncols);  // lo, -hi (MIN)
  for (std::size_t c = 0; c < ncols; ++c) {
    const ColumnSeen& s = seen[c];
    flags[4 * c] = s.text;
    flags[4 * c + 1] = s.numbers;
    flags[4 * c + 2] = s.times;
    flags[4 * c + 3] = !s.all_float32;
    span[2 * c] = s.lo;
    span[2 * c + 1] = -s.hi;
  }
  R.allreduce(flags.data(), (int)flags.size(), MPI_INT, MPI_MAX, "agreeing on the column types");
  R.allreduce(span.data(), (int)span.size(), MPI_DOUBLE, MPI_MIN, "agreeing on the column ranges");
  for (std::size_t c = 0; c < ncols; ++c) {
    ColumnSeen& s = seen[c];
    s.text = flags[4 * c];
    s.numbers = flags[4 * c + 1];
    s.times = flags[4 * c + 2];
    s.all_float32 = !flags[4 * c + 3];
    s.lo = span[2 * c];
    s.hi = -span[2 * c + 1];
  }
  const PartAgreement agreed = agreement_of(seen);
  int again = 0;
  for (const Part& p : parts) again |= reads_otherwise(p.table, agreed);
  R.allreduce(&again, 1, MPI_INT, MPI_MAX, "agreeing whether to read again");
  if (again)
    R.step("read again", [&] {
      for (Part& p : parts)
        if (reads_otherwise(p.table, agreed)) read_part(p, job.load, agreed);
    });

  // Category codes: the sorted union of every part's strings.
  std::vector<std::vector<std::string>> cats;
  for (const Part& p : parts) merge_categories(cats, categories_of(p.table, agreed));
  std::string mine;
  for (std::size_t c = 0; c < ncols; ++c) {
    if (!agreed.text[c]) continue;
    for (const std::string& s : cats[c]) mine += s + '\0';
    mine += '\x01';   // (bad_bytes refuses control bytes in fields: neither can be in a category)
  }
  if (!mine.empty()) {
    const std::vector<std::string> all = R.allgather(mine, "exchanging the categories");
    for (const std::string& part : all) {
      std::vector<std::vector<std::string>> theirs(ncols);
      std::size_t at = 0;
      for (std::size_t c = 0; c < ncols; ++c) {
        if (!agreed.text[c]) continue;
        for (;;) {
          if (part[at] == '\x01') {
            ++at;
            break;
          }
          const std::size_t z = part.find('\0', at);
          theirs[c].push_back(part.substr(at, z - at));
          at = z + 1;
        }
      }
      merge_categories(cats, theirs);
    }
    R.step("categories", [&] {
      for (Part& p : parts) recode_part(p.table, cats, agreed, job.data);
    });
  }
  // Exactness and time columns are the whole column's.
  std::vector<int> facts(2 * ncols);   // not exact, time (MAX)
  for (const Part& p : parts)
    for (std::size_t c = 0; c < ncols; ++c) {
      facts[2 * c] |= !p.table.columns[c].exact;
      facts[2 * c + 1] |= p.table.columns[c].seen.times;
    }
  R.allreduce(facts.data(), (int)facts.size(), MPI_INT, MPI_MAX, "agreeing on the columns' exactness");
  std::vector<char> exact(ncols), times(ncols);
  for (std::size_t c = 0; c < ncols; ++c) {
    exact[c] = !facts[2 * c];
    times[c] = (char)facts[2 * c + 1];
  }
  std::vector<Table> tables;
  for (Part& p : parts) {
    settle_flags(p.table, exact, times, agreed);
    tables.push_back(std::move(p.table));
    p.bytes.reset();
  }
  auto table = std::make_shared<Table>(concatenate(std::move(tables), job.data));
  pack_columns(*table);
  // The reader's warnings are about this rank's lines.
  for (const std::string& w : table->warnings) err << "amortile: warning: rank " << R.rank() << ": " << w << "\n";
  table->warnings.clear();
  return table;
}

// Whether the k-th column of the job's plot has a range given (else it comes from the data).
bool range_given(const PlotSpec& spec, std::size_t k) {
  if (spec.kind == PlotKind::Scatter) return (k == 0 ? spec.x_range : spec.y_range).has_value();
  return !spec.column_ranges.empty() || (spec.kind == PlotKind::Pcp && spec.y_range.has_value());
}

// Step 3's first half: the whole table's rows, and the data ranges of the plotted columns
// (data_range over every part: min/max of the float32 offsets, the origin added, a single value widened).
PlotSpec::Whole whole_table(Ranks& R, const RenderJob& job, const Table& table) {
  const std::vector<std::string>& names = job.spec.columns;
  std::vector<std::size_t> cols;
  R.step("columns", [&] {
    for (const std::string& n : names) cols.push_back(table.column_index(n));
  });
  std::vector<double> span(2 * cols.size());   // lo, -hi of the offsets (MIN)
  for (std::size_t k = 0; k < cols.size(); ++k) {
    const Column& c = table.columns[cols[k]];
    float lo = std::numeric_limits<float>::infinity(), hi = -lo;
    for (std::size_t r = 0; r < c.size(); ++r) {
      const float v = c.data()[r];
      if (v != v) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    span[2 * k] = lo;
    span[2 * k + 1] = -(double)hi;
  }
  R.allreduce(span.data(), (int)span.size(), MPI_DOUBLE, MPI_MIN, "agreeing on the data ranges");
  std::uint64_t rows = table.rows;
  R.allreduce(&rows, 1, MPI_UINT64_T, MPI_SUM, "counting the rows");
  PlotSpec::Whole whole;
  whole.rows = rows;
  R.step("ranges", [&] {
    for (std::size_t k = 0; k < cols.size(); ++k) {
      const Column& c = table.columns[cols[k]];
      const double lo = span[2 * k], hi = -span[2 * k + 1];
      std::pair<double, double> r{0.0, 1.0};
      if (lo <= hi) {
        if (!std::isfinite(lo) || !std::isfinite(hi)) {
          if (!range_given(job.spec, k))
            throw InputError("column '" + c.name + "' holds infinite values; give an explicit range");
        } else {
          const double dlo = c.origin + lo, dhi = c.origin + hi;
          r = dlo == dhi ? std::pair<double, double>{dlo - 1.0, dhi + 1.0} : std::pair<double, double>{dlo, dhi};
        }
      }
      whole.ranges.push_back(r);
    }
  });
  return whole;
}

// The counts as one vector for the reduction, and back.
std::vector<std::uint64_t> flatten(const RowCounts& n) {
  std::vector<std::uint64_t> v{n.read, n.skipped, n.drawn, n.missing, n.out_of_range, n.partly_drawn};
  v.insert(v.end(), n.per_category.begin(), n.per_category.end());
  return v;
}
RowCounts unflatten(const std::vector<std::uint64_t>& v) {
  RowCounts n;
  n.read = v[0];
  n.skipped = v[1];
  n.drawn = v[2];
  n.missing = v[3];
  n.out_of_range = v[4];
  n.partly_drawn = v[5];
  n.per_category.assign(v.begin() + 6, v.end());
  return n;
}

// One job of which every rank renders its part.
struct ShareJob {
  RenderJob job;
  bool quiet = false;
  PreparedJob prepared;
  RowCounts rows;   // the whole table's (on rank 0)
};

// Steps 1 to 3's first half: the job checked, its table's share read (once per table and load
// options: a batch's jobs share it), the layout and the row counts of the whole table.
void prepare_share(Ranks& R, Session& session, ShareJob& s, std::ostream& err, bool levels_on_rank_0 = false) {
  NullStream quiet_stream;
  std::ostream& rank_err = R.root() ? err : quiet_stream;
  RenderJob& job = s.job;
  R.step("options", [&] {
    if (job.auto_level && !levels_on_rank_0)
      throw InputError("--amort auto does not run under mpirun: each rank would time its own frames and choose "
                       "another level; give a fixed --amort LEVEL");
  });
  s.quiet = job.quiet;
  job.quiet = true;   // the summary, and the count of malformed rows, are rank 0's, of the whole table
  std::shared_ptr<Table>& table = session.tables[table_key(job)];
  if (!table) table = read_share(R, job, err);
  job.spec.whole = whole_table(R, job, *table);
  R.step("prepare", [&] {
    ProgressLine none{false, err, {}};
    s.prepared = prepare_render(job, session, none, rank_err);
  });
  std::vector<std::uint64_t> counts;
  R.step("count", [&] {
    std::vector<int> cols;
    for (const std::string& n : job.spec.columns) cols.push_back((int)table->column_index(n));
    counts = flatten(count_rows(*table, job.spec.kind, cols, s.prepared.scenes->ranges(), s.prepared.cat_column,
                                s.prepared.ncat));
  });
  R.sum_to_root(counts, "summing the row counts");
  if (R.root()) s.rows = unflatten(counts);
}

// The device, the table on it and the kernels first, a step of their own (timed apart from the frames).
void upload_share(Ranks& R, Session& session, ShareJob& s, std::ostream& err) {
  R.step("device", [&] {
    ProgressLine none{false, err, {}};
    session.device_table(s.job, s.prepared.key, *s.prepared.table, none);
    session.pass(s.job);
  });
}

// Step 3's second half and step 4: every rank renders its part, rank 0 sums, shades and writes.
void render_share(Ranks& R, Session& session, ShareJob& s, std::ostream& err) {
  NullStream quiet_stream;
  std::ostream& rank_err = R.root() ? err : quiet_stream;
  RenderJob& job = s.job;
  PreparedJob& prepared = s.prepared;
  if (R.root() && s.rows.skipped && !s.quiet)
    err << "amortile: skipped " << s.rows.skipped << " malformed rows of " << job.data << "\n";
  upload_share(R, session, s, err);
  if (job.sequence()) {
    // Every rank renders the same lattice frame of its part; rank 0 sums them, reconstructs against
    // the history it alone keeps, and writes.
    Runtime& rt = session.rt();
    SharedFrames shared;
    shared.writes = R.root();
    shared.rows = &s.rows;
    shared.hook = [&](const cl::Buffer& u, const Lattice& lat) {
      if (env_long("AMORTILE_TEST_MPI_KILL") == R.rank()) std::raise(SIGKILL);   // a rank that dies
      const MappedFrame v(rt, u, (std::size_t)lat.low_w * (std::size_t)lat.low_h, R.root());
      R.sum_to_root(v.data(), v.size(), "summing the frames");
      return R.root();
    };
    R.step("render", [&] {
      job.quiet = s.quiet || !R.root();
      run_render(job, session, rank_err, &prepared, &shared);
    });
    return;
  }
  Aggregate agg;
  R.step("render", [&] {
    ProgressLine none{false, err, {}};
    agg = render_aggregate(job, session, prepared, none);
  });
  if (env_long("AMORTILE_TEST_MPI_KILL") == R.rank()) std::raise(SIGKILL);   // a rank that dies
  if (prepared.cat_column < 0) {
    R.sum_to_root(agg.total_raw, "summing the aggregates");
  } else {
    for (auto& raw : agg.per_category_raw) R.sum_to_root(raw, "summing the aggregates");
  }
  R.step("write", [&] {
    if (!R.root()) return;
    if (prepared.cat_column >= 0) {
      std::fill(agg.total_raw.begin(), agg.total_raw.end(), 0);
      for (std::size_t k = 0; k < agg.per_category_raw.size(); ++k) {
        for (std::size_t i = 0; i < agg.total_raw.size(); ++i) agg.total_raw[i] += agg.per_category_raw[k][i];
        agg.per_category[k] = to_coverage(agg.per_category_raw[k]);
      }
    }
    agg.total = to_coverage(agg.total_raw);
    job.quiet = s.quiet;
    write_render(job, prepared, agg, err, &s.rows);
  });
}

int mpi_render(Ranks& R, const std::vector<std::string>& args, std::ostream& err) {
  ShareJob s;
  Session session;
  R.step("options", [&] {
    OptionMap o = parse_options("render", args);
    s.job = validate_render(o);
    if (o.count("device")) session.device_selector = o["device"];
  });
  prepare_share(R, session, s, err);
  render_share(R, session, s, err);
  return kExitOk;
}

// `amortile batch JOBS.json` under mpirun: "split": "rows" (the default) renders job after job, each
// split between the ranks as a render is, every job checked against its table before the first
// runs; "jobs" gives rank r the jobs r, r + N, r + 2N, ..., each rendered whole by one process.
int mpi_batch(Ranks& R, const std::vector<std::string>& args, std::ostream& err) {
  BatchFile batch;
  Session session;
  std::string path;
  OptionMap global;
  R.step("options", [&] {
    if (args.empty() || args[0].rfind("--", 0) == 0)
      throw InputError("batch needs a jobs file: amortile batch JOBS.json (see --help)");
    path = args[0];
    global = parse_options("batch", std::vector<std::string>(args.begin() + 1, args.end()));
    batch = read_batch(path, global);
    if (global.count("device")) session.device_selector = global.at("device");
  });
  auto where = [&](std::size_t i) { return "batch job " + std::to_string(i) + " in '" + path + "': "; };
  if (batch.split == "rows") {
    std::vector<ShareJob> jobs(batch.jobs.size());
    for (std::size_t i = 0; i < jobs.size(); ++i) {
      R.context = where(i);
      jobs[i].job = batch.jobs[i];
      prepare_share(R, session, jobs[i], err);
    }
    for (std::size_t i = 0; i < jobs.size(); ++i) {
      R.context = where(i);
      render_share(R, session, jobs[i], err);
    }
    R.context.clear();
  } else {
    std::vector<std::size_t> mine;
    for (std::size_t i = (std::size_t)R.rank(); i < batch.jobs.size(); i += (std::size_t)R.size()) mine.push_back(i);
    std::vector<PreparedJob> prepared(mine.size());
    std::size_t at = 0;
    auto each = [&](const std::function<void(std::size_t)>& f) {
      for (at = 0; at < mine.size(); ++at) {
        try {
          f(at);
        } catch (const InputError& e) {
          throw InputError(where(mine[at]) + e.what());
        } catch (const DeviceError& e) {
          throw DeviceError(where(mine[at]) + e.what());
        }
      }
    };
    R.step("prepare", [&] {
      each([&](std::size_t k) {
        ProgressLine none{false, err, {}};
        prepared[k] = prepare_render(batch.jobs[mine[k]], session, none, err);
      });
    });
    R.step("render", [&] { each([&](std::size_t k) { run_render(batch.jobs[mine[k]], session, err, &prepared[k]); }); });
  }
  if (R.root() && !global.count("quiet") && isatty(fileno(stderr)))
    err << "amortile: " << batch.jobs.size() << " jobs done\n";
  return kExitOk;
}

// `mpirun -n N amortile serve ...`: rank 0 is the server and keeps every view (camera, history,
// level controller); for each lattice frame a view renders, it sends the other ranks what the frame
// is (the view's size, the camera, the lattice), every rank renders that lattice frame of its rows,
// and rank 0 adds their 64-bit frames to its own before it reconstructs. Each rank draws its frames
// as rank 0's amortizer draws its own (amort/lattice_source.h): from buckets sorted once a zoom holds,
// and sorted when rank 0's view rests (an order of its own). A rank that fails a frame
// fails that view (rank 0 says why, the view is dropped, nothing partial is shown); the server
// serves on. The other ranks wait for orders until rank 0 stops (SIGINT / SIGTERM to it or mpirun).
struct FrameOrder {
  int op = 0;     // 0: stop (code: the exit code), 1: render a lattice frame, 2: sort for a camera at rest
  int code = 0;
  int width = 0, height = 0;
  double zoom = 1, off_x = 0, off_y = 0;
  Lattice lat{};
};

// The other ranks: each order, until the stop.
int serve_ranks(Ranks& R, Session& session, ShareJob& s) {
  ::signal(SIGINT, SIG_IGN);    // mpirun passes them on to every rank: rank 0 stops the others
  ::signal(SIGTERM, SIG_IGN);
  Runtime& rt = session.rt();
  RasterPass& pass = session.pass(s.job);
  ProgressLine none{false, std::cerr, {}};
  const DeviceTable& dt = session.device_table(s.job, s.prepared.key, *s.prepared.table, none);
  // Per view size: its layout and, as rank 0's amortizer has them, buckets sorted once a zoom holds
  // (for a frame whose zoom is the last frame's of that size, or at rank 0's order when a view rests).
  // The rank is not told when a view goes: the sizes least recently drawn go beyond kLayouts (a
  // window being resized sends a size per step; the bins take 9 bytes per pixel).
  struct Layout {
    std::unique_ptr<SceneBuilder> scenes;
    std::unique_ptr<LatticeSource> source;
    bool framed = false;
    double last_zoom = 0;
    long used = 0;
  };
  constexpr std::size_t kLayouts = 8;
  std::map<std::pair<int, int>, Layout> layouts;
  long tick = 0;
  auto layout_for = [&](const FrameOrder& o) -> Layout& {
    const std::pair<int, int> size{o.width, o.height};
    if (!layouts.count(size) && layouts.size() >= kLayouts) {
      auto oldest = layouts.begin();
      for (auto it = layouts.begin(); it != layouts.end(); ++it)
        if (it->second.used < oldest->second.used) oldest = it;
      layouts.erase(oldest);
    }
    Layout& l = layouts[size];
    l.used = ++tick;
    if (!l.scenes) {
      PlotSpec spec = s.job.spec;
      spec.width = o.width;
      spec.height = o.height;
      l.scenes = std::make_unique<SceneBuilder>(*s.prepared.table, spec);
      l.source = std::make_unique<LatticeSource>(rt, pass, dt, *l.scenes);
    }
    return l;
  };
  for (;;) {
    FrameOrder o;
    MPI_Request r;
    MPI_Ibcast(&o, (int)sizeof o, MPI_BYTE, 0, MPI_COMM_WORLD, &r);
    for (int done = 0; !done;) {   // no deadline: a server waits for its users
      MPI_Test(&r, &done, MPI_STATUS_IGNORE);
      if (!done) std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
    if (o.op == 0) return o.code;
    Camera camera;
    camera.zoom = o.zoom;
    camera.off_x = o.off_x;
    camera.off_y = o.off_y;
    if (o.op == 2) {
      // Nothing to report: a sort that fails here is tried again, and reported, by the next frame.
      try {
        Layout& l = layout_for(o);
        const long before = l.source->sorts();
        l.source->sorted_for(camera, LevelShape{o.lat.stride_x, o.lat.stride_y}, true);
        rt.queue().finish();
        R.count("sorts at rest", l.source->sorts() - before);
      } catch (const std::exception&) {
      }
      continue;
    }
    std::optional<MappedFrame> v;
    try {
      R.step("frame", [&] {
        if (env_long("AMORTILE_TEST_MPI_FAIL_FRAME") == R.rank()) throw DeviceError("a frame failed (test)");
        Layout& l = layout_for(o);
        const bool settled = !l.framed || camera.zoom == l.last_zoom;
        l.framed = true;
        l.last_zoom = camera.zoom;
        const long before = l.source->sorts();
        const cl::Buffer& u = l.source->render(camera, o.lat, settled);
        R.count("sorts in frames", l.source->sorts() - before);
        R.count("frames", 1);
        v.emplace(rt, u, (std::size_t)o.lat.low_w * (std::size_t)o.lat.low_h, false);
      });
    } catch (const RanksFailed&) {
      continue;   // rank 0 has said why and drops the view
    }
    R.sum_to_root(v->data(), v->size(), "summing the frames");
  }
}

int mpi_serve(Ranks& R, const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  ServeSetup setup;
  ShareJob s;
  Session session;
  R.step("options", [&] {
    setup = parse_serve(args);
    // The ranks render each frame's lattice without knowing which category's it is.
    if (!setup.job.color_by.empty())
      throw InputError("--color-by is not served across ranks yet; serve it from one process (amortile serve)");
    s.job = setup.job;
    session.device_selector = setup.device;
  });
  if (R.root()) err << "amortile: loading " << s.job.data << " on " << R.size() << " ranks ..." << std::endl;
  prepare_share(R, session, s, err, true);
  upload_share(R, session, s, err);
  if (!R.root()) return serve_ranks(R, session, s);
  Runtime& rt = session.rt();
  auto order = [&](const FrameOrder& o) {
    FrameOrder copy = o;
    MPI_Request r;
    MPI_Ibcast(&copy, (int)sizeof copy, MPI_BYTE, 0, MPI_COMM_WORLD, &r);
    R.wait(r, "sending the ranks a frame");
  };
  auto order_of = [](int op, const Camera& camera, int w, int h) {
    FrameOrder o;
    o.op = op;
    o.width = w;
    o.height = h;
    o.zoom = camera.zoom;
    o.off_x = camera.off_x;
    o.off_y = camera.off_y;
    return o;
  };
  View::FrameHook hook = [&](const cl::Buffer& u, const Lattice& lat, const Camera& camera, int w, int h) {
    FrameOrder o = order_of(1, camera, w, h);
    o.lat = lat;
    order(o);
    try {
      R.step("frame", [] {});
    } catch (const RanksFailed&) {
      throw DeviceError(R.last_failure());
    }
    const MappedFrame v(rt, u, (std::size_t)lat.low_w * (std::size_t)lat.low_h, true);
    R.sum_to_root(v.data(), v.size(), "summing the frames");
    return true;
  };
  View::PrepareHook prepare = [&](const Camera& camera, LevelShape shape, int w, int h) {
    FrameOrder o = order_of(2, camera, w, h);
    o.lat.stride_x = shape.ax;
    o.lat.stride_y = shape.ay;
    order(o);
  };
  setup.job = s.job;   // with the whole table's ranges and rows
  setup.job.quiet = s.quiet;
  int code = kExitOk;
  const Outcome o = attempt([&] { code = serve_prepared(setup, session, s.prepared, ViewHooks{hook, prepare}, out, err); });
  FrameOrder stop;
  stop.code = o.code != kExitOk ? o.code : code;
  order(stop);
  if (o.code != kExitOk) err << "amortile: " << o.message << "\n";
  return stop.code;
}

}  // namespace

bool launched_by_mpirun() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMIX_RANK") != nullptr;
}

int run_mpi_cli(int argc, char** argv, std::ostream& out, std::ostream& err) {
  // Serialized: the server's render thread makes rank 0's calls while its main thread waits.
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_SERIALIZED, &provided);
  int code = kExitOk;
  {
    Ranks R(err);
    std::vector<std::string> args(argv + 1, argv + argc);
    const bool help = std::find(args.begin(), args.end(), "--help") != args.end() ||
                      std::find(args.begin(), args.end(), "-h") != args.end();
    try {
      if (!args.empty() && args[0] == "render" && !help) {
        code = mpi_render(R, std::vector<std::string>(args.begin() + 1, args.end()), err);
      } else if (!args.empty() && args[0] == "serve" && !help) {
        code = mpi_serve(R, std::vector<std::string>(args.begin() + 1, args.end()), out, err);
      } else if (!args.empty() && args[0] == "batch" && !help) {
        code = mpi_batch(R, std::vector<std::string>(args.begin() + 1, args.end()), err);
      } else {
        // Anything else is one process's work: rank 0 does it, the others return its exit code.
        NullStream none;
        if (R.root()) code = run_cli(argc, argv, out, err);
        MPI_Request r;
        MPI_Ibcast(&code, 1, MPI_INT, 0, MPI_COMM_WORLD, &r);
        MPI_Wait(&r, MPI_STATUS_IGNORE);
      }
    } catch (const RanksFailed& f) {
      code = f.code;
    }
    if (code == kExitOk) R.write_times();
  }
  MPI_Finalize();
  return code;
}

}  // namespace amortile
