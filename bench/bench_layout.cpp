// The layout stage alone: one axis's exact cell edges for 20 ranges (edges on 0 and elsewhere), by
// make_axis (a few float steps from the estimate, else a bisection of the float order: at most 64
// rule evaluations per edge) against the float-by-float walk from the estimate that it replaced
// (kept here only as the "before"), interleaved. The walk crosses every float between its estimate
// and the edge: near 0 that is up to 10^9 floats.
// Usage: bench_layout [--reps N] [--walk 0|1] (--walk 0 skips the slow variant).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "bench/bench_util.h"
#include "raster/layout.h"

using namespace amortile;

namespace {

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The replaced search, as it was (raster/layout.cpp before the bisection), for the edges only.
std::vector<float> walk_edges(double lo, double hi, int n) {
  const double S = n / (hi - lo), T = -lo * S;
  auto at_or_past = [&](float v, int c) {
    const double x = (double)v * S + T;
    long long cell = x < 0 ? 0 : (long long)x;
    if (cell > n - 1) cell = n - 1;
    return cell >= c;
  };
  std::vector<float> edges;
  const float down = -std::numeric_limits<float>::infinity(), up = -down;
  for (int c = 1; c < n; ++c) {
    float e = (float)(lo + (hi - lo) * c / n);
    while (!at_or_past(e, c)) e = std::nextafter(e, up);
    while (at_or_past(std::nextafter(e, down), c)) e = std::nextafter(e, down);
    edges.push_back(e);
  }
  return edges;
}

}  // namespace

int main(int argc, char** argv) {
  std::string reps_s = "5", walk_s = "1";
  if (!bench::parse_options(argc, argv, {{"--reps", &reps_s}, {"--walk", &walk_s}})) return 1;
  const int reps = std::stoi(reps_s);
  struct Range { double lo, hi; int n; };
  const std::vector<Range> ranges = {
      {-100, 100, 600}, {-1, 1, 600}, {-60, 180, 600}, {-100, 100, 1080}, {-1, 1, 1080}, {-50, 50, 800},
      {-1000, 1000, 1920}, {-2.5, 7.5, 600}, {-1e-3, 1e-3, 600}, {-3, 5, 1080},   // edges on 0
      {-100, 101, 600}, {0, 1, 600}, {1, 2, 1080}, {0, 3000, 1920}, {-70, 1430, 1080}, {1e8, 1e8 + 640, 640},
      {0.1, 0.10001, 333}, {1e-30, 1e-29, 600}, {-3e38, 3e38, 1920}, {1700000000, 1700086400, 1920}};
  std::printf("# layout: one axis's edges, median of %d (ms); walk: once\n", reps);
  std::printf("lo,hi,cells,make_axis_ms,walk_ms,ratio,same\n");
  double total_b = 0, total_w = 0;
  for (const Range& r : ranges) {
    std::vector<double> tb;
    std::vector<float> edges;
    for (int k = 0; k < reps; ++k) {
      edges.clear();
      const double t0 = now_ms();
      make_axis(r.lo, r.hi, 0, r.n, false, 0, edges);
      tb.push_back(now_ms() - t0);
    }
    double tw = -1;
    bool same = true;
    if (walk_s != "0") {
      const double t0 = now_ms();
      const std::vector<float> w = walk_edges(r.lo, r.hi, r.n);
      tw = now_ms() - t0;
      for (int c = 1; c < r.n; ++c) same &= w[c - 1] == edges[c];
    }
    const double b = bench::median(tb);
    total_b += b;
    total_w += tw;
    std::printf("%.9g,%.9g,%d,%.3f,%.3f,%.1f,%d\n", r.lo, r.hi, r.n, b, tw, tw / b, same ? 1 : 0);
  }
  std::printf("# total: make_axis %.2f ms, walk %.1f ms\n", total_b, total_w);
  return 0;
}
