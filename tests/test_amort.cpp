// Amortization: sampling sequences, the reconstruction kernel against its twin, exact convergence to
// the native render, pans with the world- and screen-anchored phase, zoom, level changes, refresh.
#include <gtest/gtest.h>

#include <malloc.h>
#include <unistd.h>

#include <chrono>
#include <climits>
#include <cmath>
#include <map>
#include <cstdio>
#include <fstream>
#include <random>
#include <set>
#include <thread>
#include <tuple>

#include "amort/amortizer.h"
#include "amort/camera_path.h"
#include "amort/cases.h"
#include "amort/reconstruct.h"
#include "amort/sampling.h"
#include "host/error.h"
#include "raster/line_walk.h"
#include "raster/raster_cpu.h"
#include "raster/shade.h"
#include "tests/ds_reference.h"
#include "tests/live_buffers.h"

using namespace amortile;

namespace {

Runtime& rt() { return Runtime::shared(); }

const Table& flights_rows(std::size_t rows) {
  static std::map<std::size_t, std::unique_ptr<Table>> cache;
  auto& t = cache[rows];
  if (!t) {
    t = std::make_unique<Table>(load_table(AMORTILE_SOURCE_DIR "/data/flights-100k.csv"));
    t->rows = rows;
    for (auto& c : t->columns) c.values.resize(rows);
    // A few NaN holes break polylines and drop points.
    for (std::size_t r = 5; r < rows; r += 101) t->columns[2].values[r] = std::nanf("");
  }
  return *t;
}

struct Fixture {
  const Table& table;
  DeviceTable dt;
  RasterPass pass;
  SceneBuilder scenes;
  Fixture(const Table& t, PlotSpec spec)
      : table(t), dt(upload_table(rt(), t)), pass(rt()), scenes(t, std::move(spec)) {}
  std::vector<std::uint64_t> native(const Camera& c = {}) {
    const PlotSpec& s = scenes.spec();
    return pass.render(dt, scenes.build(c), native_lattice(s.width, s.height));
  }
};

PlotSpec spec_of(const std::string& kind, int W, int H, float size) {
  PlotSpec s;
  s.kind = parse_plot(kind);
  s.width = W;
  s.height = H;
  if (kind == "scatter") s.columns = {"distance", "delay"};
  else if (kind == "splom") s.columns = {"day", "hour", "delay"};
  else s.columns = {"day", "hour", "delay", "distance"};
  if (kind == "pcp") s.line_width = size; else s.point_size = size;
  return s;
}

std::size_t count_diff(const std::vector<std::uint64_t>& a, const std::vector<std::uint64_t>& b) {
  if (a.size() != b.size()) return ~std::size_t(0);
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) n += a[i] != b[i];
  return n;
}

// A device copy of a host vector (read-write).
template <class T>
cl::Buffer on_device(std::vector<T>& v) {
  return cl::Buffer(rt().context(), CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, v.size() * sizeof(T), v.data());
}

}  // namespace

TEST(SamplingSequence, MatchesTheDesignNotes) {
  using V = std::vector<std::pair<int, int>>;
  EXPECT_EQ(sampling_sequence(2, 2), (V{{0, 0}, {1, 1}, {0, 1}, {1, 0}}));
  EXPECT_EQ(sampling_sequence(3, 3), (V{{0, 0}, {2, 2}, {0, 2}, {2, 0}, {1, 1}, {0, 1}, {2, 1}, {1, 0}, {1, 2}}));
  EXPECT_EQ(sampling_sequence(4, 1), (V{{0, 0}, {2, 0}, {1, 0}, {3, 0}}));
  EXPECT_EQ(sampling_sequence(5, 1), (V{{0, 0}, {4, 0}, {2, 0}, {1, 0}, {3, 0}}));
  EXPECT_EQ(sampling_sequence(1, 4), (V{{0, 0}, {0, 2}, {0, 1}, {0, 3}}));
  EXPECT_EQ(sampling_sequence(1, 1), (V{{0, 0}}));
}

TEST(SamplingSequence, EveryPhaseExactlyOncePerCycle) {
  for (int a = 1; a <= 16; ++a)
    for (Mode m : {Mode::Isotropic, Mode::Horizontal, Mode::Vertical}) {
      LevelShape s = level_shape(a, m);
      auto seq = sampling_sequence(s.ax, s.ay);
      std::set<std::pair<int, int>> seen(seq.begin(), seq.end());
      EXPECT_EQ(seq.size(), (std::size_t)s.ax * s.ay) << a << " " << mode_name(m);
      EXPECT_EQ(seen.size(), seq.size()) << a << " " << mode_name(m);
      for (auto [x, y] : seq) {
        EXPECT_LT(x, s.ax);
        EXPECT_LT(y, s.ay);
      }
    }
  EXPECT_THROW(level_shape(0, Mode::Isotropic), InputError);
}

TEST(Reconstruct, KernelEqualsTwinOnRandomInputs) {
  std::mt19937 rng(20261214);
  ReconstructPass pass(rt());
  const float inf = std::numeric_limits<float>::infinity();
  for (int trial = 0; trial < 16; ++trial) {
    const int rule = (trial / 2) % 2;   // paper, robust
    int W = 17 + rng() % 90, H = 9 + rng() % 70;
    int ax = 1 + rng() % 7, ay = 1 + rng() % 7;
    Lattice lat = frame_lattice(W, H, {ax, ay}, rng() % ax, rng() % ay);
    std::size_t n = (std::size_t)W * H, nl = (std::size_t)lat.low_w * lat.low_h;
    std::vector<std::uint64_t> u(nl), a(n);
    std::vector<WorldPos> ap(n);
    for (auto& v : u) v = rng() % 5000;
    for (auto& v : a) v = 10000 + rng() % 5000;   // history values are told apart from U's
    ReconParams p{};
    p.lat = lat;
    float z = trial % 3 == 0 ? 1.0f : 0.8f + 0.05f * (rng() % 8);
    p.world_sx = p.world_sy = 1.0f / z;
    p.world_ox = -(float)(rng() % 7);
    p.world_oy = (float)(rng() % 5);
    p.prev_sx = p.prev_sy = trial % 3 == 0 ? 1.0f : 0.97f;
    const bool still = trial % 2 == 0;   // a static camera: the history sample of pixel i is pixel i
    p.prev_ox = still ? 0.0f : (float)(rng() % 9) - 4.0f;
    p.prev_oy = still ? 0.0f : (float)(rng() % 9) - 4.0f;
    if (still) p.prev_sx = p.prev_sy = 1.0f;
    p.history = trial % 4 != 0;
    p.rule = rule;
    p.scale_tol = trial % 3 == 0 ? 0.0f : 0.1f;
    p.clamp = (trial / 2) % 2;   // off-scale history dropped, or clamped to the lattice's range (below 10000)
    // History scales: most the current one, some 5% off (within 0.1), some 30% off.
    std::vector<float> as(n);
    for (auto& s : as) {
      const int k = rng() % 10;
      s = p.world_sx * (k < 6 ? 1.0f : k < 8 ? 1.05f : 1.3f);
    }
    // History positions: missing, NaN, far off, or near the world position of the pixel they were
    // taken at (then history wins against a farther current sample).
    std::uniform_real_distribution<float> pos(-5.0f, (float)W + 5.0f), jitter(-0.3f, 0.3f);
    for (std::size_t i = 0; i < n; ++i) {
      int kind = rng() % 10;
      float wx = ((float)(i % W) + 0.5f) * p.world_sx + p.world_ox, wy = ((float)(i / W) + 0.5f) * p.world_sy + p.world_oy;
      ap[i] = kind == 0 ? WorldPos{inf, inf} : kind == 1 ? WorldPos{std::nanf(""), 0.0f}
            : kind < 4 ? WorldPos{pos(rng), pos(rng)} : WorldPos{wx + jitter(rng), wy + jitter(rng)};
      // Ties: the history sample stands exactly where the nearest current sample does.
      int cx = at_nearest_sample((int)(i % W), lat.stride_x, lat.phase_x, W);
      int cy = at_nearest_sample((int)(i / W), lat.stride_y, lat.phase_y, H);
      if (kind == 4 && still && cx >= 0 && cy >= 0)
        ap[i] = WorldPos{((float)cx + 0.5f) * p.world_sx + p.world_ox, ((float)cy + 0.5f) * p.world_sy + p.world_oy};
    }
    std::vector<std::uint64_t> b_cpu;
    std::vector<WorldPos> bp_cpu;
    std::vector<float> bs_cpu;
    reconstruct_cpu(u, a, ap, as, p, b_cpu, bp_cpu, bs_cpu);
    cl::Buffer U = on_device(u), A = on_device(a), AP = on_device(ap), AS = on_device(as);
    cl::Buffer B(rt().context(), CL_MEM_READ_WRITE, n * 8), BP(rt().context(), CL_MEM_READ_WRITE, n * 8),
        BS(rt().context(), CL_MEM_READ_WRITE, n * 4);
    // Every other clamping trial takes the clamp ranges from the lattice's table (the twin forms
    // them per pixel).
    p.clamp_table = p.clamp && (trial / 4) % 2;
    if (p.clamp_table) pass.clamp_ranges(U, lat);
    pass.run(U, A, AP, AS, p, B, BP, BS);
    std::vector<std::uint64_t> b(n);
    std::vector<WorldPos> bp(n);
    std::vector<float> bs(n);
    rt().queue().enqueueReadBuffer(B, CL_TRUE, 0, n * 8, b.data());
    rt().queue().enqueueReadBuffer(BP, CL_TRUE, 0, n * 8, bp.data());
    rt().queue().enqueueReadBuffer(BS, CL_TRUE, 0, n * 4, bs.data());
    EXPECT_EQ(count_diff(b, b_cpu), 0u) << "trial " << trial;
    EXPECT_TRUE(bs == bs_cpu) << "trial " << trial;
    if (rule == 1 && p.history) {
      // Robust: history taken at a scale off by more than the tolerance is never used as it is
      // (dropped, or clamped into the range of U's values, all below 10000).
      std::size_t stale_used = 0;
      for (std::size_t i = 0; i < n; ++i) stale_used += b[i] >= 10000 && std::abs(bs[i] - p.world_sx) > p.scale_tol * p.world_sx;
      EXPECT_EQ(stale_used, 0u) << "trial " << trial;
    }
    std::size_t pos_diff = 0, first = n;
    for (std::size_t i = 0; i < n; ++i)
      if (std::memcmp(&bp[i], &bp_cpu[i], 8) != 0) { ++pos_diff; if (first == n) first = i; }
    EXPECT_EQ(pos_diff, 0u) << "trial " << trial << " first at " << first << ": " << (first < n ? bp[first].x : 0) << ","
                            << (first < n ? bp[first].y : 0) << " vs " << (first < n ? bp_cpu[first].x : 0) << ","
                            << (first < n ? bp_cpu[first].y : 0);
    std::size_t from_history = 0;
    for (std::size_t i = 0; i < n; ++i) from_history += b[i] >= 10000;
    std::size_t ties = 0;
    for (std::size_t i = 0; i < n; ++i) {
      int cx = at_nearest_sample((int)(i % W), lat.stride_x, lat.phase_x, W);
      int cy = at_nearest_sample((int)(i / W), lat.stride_y, lat.phase_y, H);
      if (!p.history || !still || cx < 0 || cy < 0 || (cx == (int)(i % W) && cy == (int)(i / W))) continue;
      float wx = ((float)cx + 0.5f) * p.world_sx + p.world_ox, wy = ((float)cy + 0.5f) * p.world_sy + p.world_oy;
      if (ap[i].x == wx && ap[i].y == wy) {
        ++ties;
        EXPECT_LT(b[i], 10000u) << "a tie must go to the new sample";
      }
    }
    if (p.history && still && ax * ay > 1) {
      EXPECT_GT(ties, 0u) << "trial " << trial;
    }
    if (p.history && still && ax * ay > 1) {
      EXPECT_GT(from_history, n / 10) << "trial " << trial;
    }
    if (!p.history) {
      EXPECT_EQ(from_history, 0u);
    }
  }
}

TEST(Reconstruct, InPlaceStillCameraEqualsTheTwin) {
  // For a camera that did not move, the in-place kernel writes only changed pixels; the result must
  // equal the ping-pong twin. (Invariant kept by the amortizer: a pixel whose position is infinite
  // holds 0.)
  std::mt19937 rng(7);
  ReconstructPass pass(rt());
  const float inf = std::numeric_limits<float>::infinity();
  for (int trial = 0; trial < 10; ++trial) {
    int W = 13 + rng() % 80, H = 7 + rng() % 60, ax = 1 + rng() % 6, ay = 1 + rng() % 6;
    Lattice lat = frame_lattice(W, H, {ax, ay}, rng() % ax, rng() % ay);
    std::size_t n = (std::size_t)W * H, nl = (std::size_t)lat.low_w * lat.low_h;
    std::vector<std::uint64_t> u(nl), a(n);
    std::vector<WorldPos> ap(n);
    for (auto& v : u) v = rng() % 5000;
    ReconParams p{};
    p.lat = lat;
    p.world_sx = p.world_sy = 1.0f;
    p.world_ox = -(float)(rng() % 5);
    p.world_oy = (float)(rng() % 5);
    p.prev_sx = p.prev_sy = 1.0f;
    p.history = 1;
    p.rule = trial % 2;
    p.scale_tol = 0.02f;
    p.tiles_w = (W + AT_CHANGE_TILE - 1) / AT_CHANGE_TILE;
    p.tiles_h = (H + AT_CHANGE_TILE - 1) / AT_CHANGE_TILE;
    std::vector<float> as(n);
    for (auto& s : as) s = rng() % 4 ? 1.0f : 1.25f;
    std::vector<cl_int> flags((std::size_t)p.tiles_w * p.tiles_h + 1, 0);
    p.clamp = trial % 5 != 0;   // off-scale history (scale 1.25) clamped, from the table on odd trials
    p.clamp_table = p.clamp && trial % 2;
    std::uniform_real_distribution<float> jitter(-1.5f, 1.5f);
    for (std::size_t i = 0; i < n; ++i) {
      float wx = ((float)(i % W) + 0.5f) + p.world_ox, wy = ((float)(i / W) + 0.5f) + p.world_oy;
      bool missing = rng() % 5 == 0;
      ap[i] = missing ? WorldPos{inf, inf} : WorldPos{wx + jitter(rng), wy + jitter(rng)};
      a[i] = missing ? 0 : 10000 + rng() % 5000;
    }
    std::vector<std::uint64_t> b_cpu;
    std::vector<WorldPos> bp_cpu;
    std::vector<float> bs_cpu;
    reconstruct_cpu(u, a, ap, as, p, b_cpu, bp_cpu, bs_cpu);
    cl::Buffer U = on_device(u), A = on_device(a), AP = on_device(ap), AS = on_device(as), F = on_device(flags);
    std::vector<cl_int> stamps(n, 0);
    cl::Buffer ST = on_device(stamps);
    if (p.clamp_table) pass.clamp_ranges(U, lat);
    pass.run_still(U, A, AP, AS, F, ST, p);
    std::vector<std::uint64_t> b(n);
    std::vector<WorldPos> bp(n);
    std::vector<float> bs(n);
    rt().queue().enqueueReadBuffer(A, CL_TRUE, 0, n * 8, b.data());
    rt().queue().enqueueReadBuffer(AP, CL_TRUE, 0, n * 8, bp.data());
    rt().queue().enqueueReadBuffer(AS, CL_TRUE, 0, n * 4, bs.data());
    EXPECT_EQ(count_diff(b, b_cpu), 0u) << "trial " << trial << " rule " << p.rule;
    EXPECT_EQ(std::memcmp(bp.data(), bp_cpu.data(), n * 8), 0) << "trial " << trial;
    EXPECT_TRUE(bs == bs_cpu) << "trial " << trial;
    std::size_t kept = 0;
    for (auto v : b) kept += v >= 10000;
    if (ax * ay > 1) {
      EXPECT_GT(kept, n / 20) << "trial " << trial;
    }
  }
}

TEST(Reconstruct, ConvergedStillCameraEqualsInPlaceAndTwin) {
  // Every pixel holding its own sample (Ap[i] = pixel i's world position, as the kernels compute it):
  // the lattice-only kernel equals the in-place one and the ping-pong twin, at random sizes, strides,
  // phases, zooms and offsets.
  std::mt19937 rng(11);
  ReconstructPass pass(rt());
  for (int trial = 0; trial < 12; ++trial) {
    int W = 13 + rng() % 80, H = 7 + rng() % 60, ax = 1 + rng() % 7, ay = 1 + rng() % 7;
    Lattice lat = frame_lattice(W, H, {ax, ay}, rng() % ax, rng() % ay);
    std::size_t n = (std::size_t)W * H, nl = (std::size_t)lat.low_w * lat.low_h;
    ReconParams p{};
    p.lat = lat;
    p.world_sx = p.world_sy = std::ldexp(1.0f, (int)(rng() % 9) - 4) * (1.0f + (rng() % 100) / 137.0f);
    p.world_ox = -(float)(rng() % 500) / 7.0f;
    p.world_oy = (float)(rng() % 500) / 3.0f;
    p.prev_sx = p.prev_sy = 1.0f;
    p.history = 1;
    p.rule = trial % 2;
    p.tiles_w = (W + AT_CHANGE_TILE - 1) / AT_CHANGE_TILE;
    p.tiles_h = (H + AT_CHANGE_TILE - 1) / AT_CHANGE_TILE;
    std::vector<float> as(n, p.world_sx);
    std::vector<cl_int> flags((std::size_t)p.tiles_w * p.tiles_h + 1, 0);
    std::vector<std::uint64_t> u(nl), a(n);
    std::vector<WorldPos> ap(n);
    for (auto& v : u) v = rng() % 5000;
    for (std::size_t i = 0; i < n; ++i) {
      const float x = (float)(i % W), y = (float)(i / W);
      ap[i] = WorldPos{(x + 0.5f) * p.world_sx + p.world_ox, (y + 0.5f) * p.world_sy + p.world_oy};
      a[i] = 10000 + rng() % 5000;
    }
    std::vector<std::uint64_t> b_cpu;
    std::vector<WorldPos> bp_cpu;
    std::vector<float> bs_cpu;
    reconstruct_cpu(u, a, ap, as, p, b_cpu, bp_cpu, bs_cpu);
    cl::Buffer U = on_device(u), A1 = on_device(a), AP1 = on_device(ap), A2 = on_device(a), AP2 = on_device(ap);
    cl::Buffer AS1 = on_device(as), AS2 = on_device(as), F = on_device(flags);
    std::vector<cl_int> stamps(n, 0);
    cl::Buffer ST = on_device(stamps);
    pass.run_still(U, A1, AP1, AS1, F, ST, p);
    pass.run_converged(U, A2, AP2, AS2, p);
    std::vector<std::uint64_t> b1(n), b2(n);
    std::vector<WorldPos> bp1(n), bp2(n);
    rt().queue().enqueueReadBuffer(A1, CL_TRUE, 0, n * 8, b1.data());
    rt().queue().enqueueReadBuffer(AP1, CL_TRUE, 0, n * 8, bp1.data());
    rt().queue().enqueueReadBuffer(A2, CL_TRUE, 0, n * 8, b2.data());
    rt().queue().enqueueReadBuffer(AP2, CL_TRUE, 0, n * 8, bp2.data());
    EXPECT_EQ(count_diff(b2, b_cpu), 0u) << "trial " << trial;
    EXPECT_EQ(count_diff(b1, b_cpu), 0u) << "trial " << trial;
    EXPECT_EQ(std::memcmp(bp2.data(), bp_cpu.data(), n * 8), 0) << "trial " << trial;
    EXPECT_EQ(std::memcmp(bp1.data(), bp_cpu.data(), n * 8), 0) << "trial " << trial;
    std::size_t from_u = 0;
    for (auto v : b2) from_u += v < 10000;
    EXPECT_GE(from_u, nl / 2) << "trial " << trial;   // the samples did land (most lattice pixels are inside)
  }
}

TEST(LatticeWalk, ReturnMapGivesTheFirstReturnByBruteForce) {
  // at_return_map against stepping the rotation x -> x + D mod M one step at a time: from every
  // window position tried, the next hit comes after exactly the steps the map says, with the
  // displacement and minor-offset advance it says.
  std::mt19937 rng(7);
  std::size_t checked = 0;
  for (int trial = 0; trial < 6000; ++trial) {
    const int A = trial < 3000 ? 1 + (int)(rng() % 40) : 1 + (int)(rng() % 3000);
    const int B = (int)(rng() % (A + 1));
    const int sa = 1 + (int)(rng() % 16), sb = 2 + (int)(rng() % 15);
    const AtReturnMap rm = at_return_map(A, B, sa, sb);
    ASSERT_EQ(rm.w, 2 * A);
    ASSERT_EQ(rm.M, 2 * A * sb);
    ASSERT_EQ(rm.D, (2 * B * sa) % rm.M);
    ASSERT_GE(rm.e1 + rm.e2, rm.w);   // the three-distance theorem: the return intervals do not overlap
    for (int probe = 0; probe < 8; ++probe) {
      const long x0 = rng() % rm.w;
      const long num0 = x0 + (long)(rng() % 1000) * rm.M;   // any num with this window position, rho = 0
      long x = x0, num = num0, steps = 0;
      do {
        x = (x + rm.D) % rm.M;
        num += 2L * B * sa;
        ++steps;
      } while (x >= rm.w && steps <= 2L * rm.M);
      const int kind = at_return_kind(rm, (int)x0);
      long want_steps = kind == 1 ? rm.k1 : kind == 2 ? rm.k2 : (long)rm.k1 + rm.k2;
      long want_dx = kind == 1 ? rm.e1 : kind == 2 ? -rm.e2 : (long)rm.e1 - rm.e2;
      long want_dk = kind == 1 ? rm.dk1 : kind == 2 ? rm.dk2 : (long)rm.dk1 + rm.dk2;
      ASSERT_LT(x, rm.w) << "A=" << A << " B=" << B << " sa=" << sa << " sb=" << sb;
      ASSERT_EQ(steps, want_steps) << "A=" << A << " B=" << B << " sa=" << sa << " sb=" << sb << " x0=" << x0;
      ASSERT_EQ(x - x0, want_dx);
      ASSERT_EQ(num / (2 * A) - num0 / (2 * A), want_dk);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 48000u);
}

TEST(LatticeWalk, LatticeFramesOfLinesEqualTheTwinJumpingOrStepping) {
  // Width-0 PCP lines on lattice frames of every phase: the hit lists (the default; the kernel's own
  // walk for the segments a zoomed, panned camera clips), hit lists over their budget (which fall back
  // to the walk table), the walk table, the kernel's jumps alone, and plain stepping all give the
  // twin's bits. Strides 1..7 on either axis, the shapes of all three modes and the native lattice.
  const Table& t = flights_rows(3000);
  PlotSpec spec = spec_of("pcp", 301, 173, 0.0f);
  SceneBuilder scenes(t, spec);
  DeviceTable dt = upload_table(rt(), t);
  RasterConfig lists_cfg, budget_cfg, table_cfg, jump_cfg, step_cfg;
  budget_cfg.hit_list_max = 1000;
  table_cfg.hit_list_max = jump_cfg.hit_list_max = step_cfg.hit_list_max = 0;
  table_cfg.jump_min_stride = 2;
  jump_cfg.jump_min_stride = 0;
  step_cfg.jump_min_stride = 0;
  step_cfg.defines = "-DAT_LINES_STEP";
  struct Variant { const char* name; RasterPass pass; };
  Variant variants[] = {{"lists", RasterPass(rt(), lists_cfg)}, {"lists over budget", RasterPass(rt(), budget_cfg)},
                        {"table", RasterPass(rt(), table_cfg)}, {"jump", RasterPass(rt(), jump_cfg)},
                        {"step", RasterPass(rt(), step_cfg)}};
  Camera zoomed;
  zoomed.zoom_about(1.7, 100, 60);
  zoomed.pan(-37, 11);
  std::size_t frames = 0;
  for (const Camera& cam : {Camera{}, zoomed}) {
    const Scene scene = scenes.build(cam);
    for (LevelShape shape : {LevelShape{3, 3}, LevelShape{4, 4}, LevelShape{7, 7}, LevelShape{2, 2}, LevelShape{5, 1},
                             LevelShape{1, 6}, LevelShape{3, 2}, LevelShape{1, 1}})
      for (auto [px, py] : sampling_sequence(shape.ax, shape.ay)) {
        const Lattice lat = frame_lattice(301, 173, shape, px, py);
        const auto twin = raster_cpu(t, scene, lat);
        for (Variant& v : variants)
          ASSERT_EQ(count_diff(v.pass.render(dt, scene, lat), twin), 0u)
              << v.name << " " << shape.ax << "x" << shape.ay << " phase " << px << "," << py;
        ++frames;
      }
  }
  EXPECT_EQ(frames, 2u * (9 + 16 + 49 + 4 + 5 + 6 + 6 + 1));
}

TEST(LatticeWalk, ImagesTallerThan2047RowsFindTheirHitLists) {
  // A segment's list is found by y0 / stride_y as a multiply and a shift: at stride 1 the product is
  // y0 * 2^21, past 32 bits from row 2048 on (it wrapped once). Native and 1-D horizontal lattices
  // (stride_y = 1) and an isotropic one on a 31 x 2300 image, against the twin.
  const Table& t = flights_rows(400);
  SceneBuilder scenes(t, spec_of("pcp", 31, 2300, 0.0f));
  const Scene scene = scenes.build({});
  DeviceTable dt = upload_table(rt(), t);
  RasterPass pass(rt());
  for (LevelShape shape : {LevelShape{1, 1}, LevelShape{3, 1}, LevelShape{2, 2}}) {
    const Lattice lat = frame_lattice(31, 2300, shape, shape.ax - 1, 0);
    const auto twin = raster_cpu(t, scene, lat);
    std::uint64_t low = 0;
    for (std::size_t i = (std::size_t)lat.low_w * (2048 / lat.stride_y); i < twin.size(); ++i) low += twin[i];
    ASSERT_GT(low, 0u);   // the rows past 2047 hold hits
    EXPECT_EQ(count_diff(pass.render(dt, scene, lat), twin), 0u) << shape.ax << "x" << shape.ay;
  }
}

TEST(LatticeWalk, HitListsHoldEveryHitOfTheirClassOnce) {
  // Independent of the kernels: each listed class (pair, dy, y0 mod stride_y) against a brute-force
  // Bresenham of its representative segment, filtered to the lattice. Isotropic, both 1-D shapes and
  // the native lattice; the vertex flag says whether the first hit is the start pixel.
  // Built on 1, 2, 3 and 5 threads (the same table each time), and with the camera panned so that
  // the first axis lies left of the image (its pair listed by stepping, hits kept in the image).
  const Table& t = flights_rows(300);
  SceneBuilder scenes(t, spec_of("pcp", 97, 61, 0.0f));
  Camera panned;
  panned.pan(-10, 0);
  std::size_t lists = 0, clipped = 0;
  for (const Scene& scene : {scenes.build({}), scenes.build(panned)})
  for (LevelShape shape : {LevelShape{3, 3}, LevelShape{4, 1}, LevelShape{1, 5}, LevelShape{1, 1}}) {
    const Lattice lat = frame_lattice(97, 61, shape, shape.ax - 1, shape.ay / 2);
    LineWalkOptions o;
    o.max_hits = 1u << 20;
    o.full_rate = true;
    o.threads = 1;
    const LineWalkTable wt = build_line_walks(scene, lat, o);
    ASSERT_FALSE(wt.heads.empty());
    for (unsigned threads : {2u, 3u, 5u}) {
      o.threads = threads;
      const LineWalkTable other = build_line_walks(scene, lat, o);
      ASSERT_EQ(other.hits, wt.hits) << threads << " threads";
      ASSERT_EQ(other.heads.size(), wt.heads.size());
      for (std::size_t k = 0; k < wt.heads.size(); ++k)
        ASSERT_TRUE(other.heads[k].begin == wt.heads[k].begin && other.heads[k].info == wt.heads[k].info) << k;
    }
    const int H = lat.native_h, sy = lat.stride_y;
    for (std::size_t k = 0; k + 1 < scene.axes.size(); ++k) {
      const int x0 = scene.axes[k].x_pix, x1 = scene.axes[k + 1].x_pix;
      for (int dy = -(H - 1); dy <= H - 1; ++dy)
        for (int r = 0; r < sy; ++r) {
          // Datashader's Bresenham from (x0, r) to (x1, r + dy), in its frame (y up: y_up = -y).
          std::vector<int> want;
          const auto pixels = test::ds_bresenham_up(x0, -r, x1, -(r + dy));
          for (std::size_t n = 0; n < pixels.size(); ++n) {
            const int x = pixels[n].first, y = -pixels[n].second;
            if (x < 0 || x >= lat.native_w) continue;   // a clipped pair keeps the image's columns
            const int lx = x - lat.phase_x, ly = y - lat.phase_y;
            auto fmod = [](int v, int m) { return ((v % m) + m) % m; };
            if (fmod(lx, lat.stride_x) || fmod(ly, lat.stride_y)) continue;
            const int s = lx / lat.stride_x, tt = (ly - fmod(ly, lat.stride_y)) / lat.stride_y;
            want.push_back(tt * lat.low_w + s);
            if (n == 0) want.push_back(-1);   // marks "the first hit is the vertex"
          }
          const AtHitHead h = wt.heads[(k * wt.span + dy + H - 1) * sy + r];
          ASSERT_GE(h.info, 0) << "pair " << k << " dy " << dy << " r " << r;
          std::vector<int> got(wt.hits.begin() + h.begin, wt.hits.begin() + h.begin + (h.info >> 1));
          if (h.info & 1) got.insert(got.begin() + 1, -1);
          ASSERT_EQ(got, want) << shape.ax << "x" << shape.ay << " pair " << k << " dy " << dy << " r " << r;
          ++lists;
          clipped += x0 < 0;
        }
    }
  }
  EXPECT_GT(lists, 1000u);
  EXPECT_GT(clipped, 100u);
}

TEST(Amortizer, FirstFrameIsNearestNeighbourUpscalingOfTheLattice) {
  Fixture f(flights_rows(20000), spec_of("pcp", 203, 117, 0.0f));
  for (int a : {2, 3, 5}) {
    Amortizer am(rt(), f.pass, f.dt, f.scenes);
    am.set_rule(ReconRule::Paper);
    FrameInfo info = am.render({}, a, Mode::Isotropic);
    auto out = am.accumulation();
    Lattice lat = frame_lattice(203, 117, {a, a}, info.phase_x, info.phase_y);
    auto u = f.pass.render(f.dt, f.scenes.build({}), lat);
    // Nearest lattice pixel per axis, computed here by brute force: ties to the lower one.
    auto nearest = [&](int x, int phase, int n) {
      int best = -1;
      for (int c = phase; c < n; c += a)
        if (best < 0 || std::abs(c - x) < std::abs(best - x)) best = c;
      return best;
    };
    std::size_t bad = 0;
    for (int y = 0; y < 117; ++y)
      for (int x = 0; x < 203; ++x) {
        int cx = nearest(x, info.phase_x, 203), cy = nearest(y, info.phase_y, 117);
        std::uint64_t want = u[((cy - info.phase_y) / a) * lat.low_w + (cx - info.phase_x) / a];
        bad += out[y * 203 + x] != want;
      }
    EXPECT_EQ(bad, 0u) << "a = " << a;
  }
}

TEST(Amortizer, StaticViewConvergesExactlyToTheNativeRender) {
  const Table& t = flights_rows(4000);
  struct Scene { const char* kind; float size; };
  const std::vector<Scene> scenes = {{"scatter", 1}, {"scatter", 3}, {"splom", 1}, {"splom", 3}, {"pcp", 0}, {"pcp", 1.5f}};
  std::size_t cases = 0;
  for (auto [W, H] : std::vector<std::pair<int, int>>{{1001, 601}, {853, 480}})
    for (auto sc : scenes) {
      Fixture f(t, spec_of(sc.kind, W, H, sc.size));
      const auto native = f.native();
      ShadeOptions so;
      const RgbaImage native_img = shade(to_coverage(native), W, H, so);
      for (int a : {1, 2, 3, 4, 5, 6, 7, 8, 16})
        for (Mode m : {Mode::Isotropic, Mode::Horizontal, Mode::Vertical}) {
          if (a == 1 && m != Mode::Isotropic) continue;
          if (a > 4 && m != Mode::Isotropic && W == 853) continue;   // keep the suite fast
          for (ReconRule rule : {ReconRule::Robust, ReconRule::Paper}) {
          if (rule == ReconRule::Paper && a != 4) continue;   // the rules differ before convergence only
          Amortizer am(rt(), f.pass, f.dt, f.scenes);
          am.set_rule(rule);
          const int frames = m == Mode::Isotropic ? a * a : a;
          for (int k = 0; k < frames; ++k) am.render({}, a, m);
          auto out = am.accumulation();
          ASSERT_EQ(count_diff(out, native), 0u) << sc.kind << " " << sc.size << " " << W << "x" << H << " a=" << a
                                                  << " " << mode_name(m) << " " << rule_name(rule);
          EXPECT_TRUE(shade(to_coverage(out), W, H, so).pixels == native_img.pixels);
          if (W == 853 && a <= 4) {
            // Another cycle and a frame: the still frames that write only their lattice stay exact.
            for (int k = 0; k <= frames; ++k) am.render({}, a, m);
            ASSERT_EQ(count_diff(am.accumulation(), native), 0u) << "converged " << sc.kind << " a=" << a << " " << mode_name(m);
          }
          ++cases;
          }
        }
    }
  EXPECT_GT(cases, 200u);
}

// A level larger than the image (a lattice of one sample, or none in a row or column of the image):
// the cycle still converges to the native render, every pixel.
TEST(Amortizer, LevelsLargerThanTheImageConvergeExactly) {
  const Table& t = flights_rows(4000);
  std::size_t cases = 0;
  for (auto [W, H] : std::vector<std::pair<int, int>>{{10, 6}, {3, 2}, {1, 1}, {17, 1}})
    for (auto [kind, size] : std::vector<std::pair<const char*, float>>{{"scatter", 1}, {"scatter", 3}, {"pcp", 0}}) {
      PlotSpec spec = spec_of(kind, W, H, size);
      spec.margin = 0;
      std::unique_ptr<Fixture> f;
      try {
        f = std::make_unique<Fixture>(t, spec);
      } catch (const InputError&) {
        continue;   // a PCP needs a pixel per axis
      }
      const auto native = f->native();
      for (int a : {2, 7, 16})
        for (Mode m : {Mode::Isotropic, Mode::Vertical}) {
          Amortizer am(rt(), f->pass, f->dt, f->scenes);
          const int frames = m == Mode::Isotropic ? a * a : a;
          for (int k = 0; k < frames; ++k) am.render({}, a, m);
          ASSERT_EQ(count_diff(am.accumulation(), native), 0u) << kind << " " << W << "x" << H << " a=" << a << " " << mode_name(m);
          ++cases;
        }
    }
  EXPECT_GT(cases, 40u);
}

namespace {
// Frames during which world column/row of screen pixel x at frame t has been on screen, pan d/frame.
int frames_in_view(int x, int t, int d, int n) {
  int c = 0;
  for (int s = 0; s <= t; ++s) {
    int xs = x - d * (t - s);
    c += xs >= 0 && xs < n;
  }
  return c;
}
}  // namespace

TEST(Amortizer, PanWithWorldAnchoredPhaseIsExactWhereverSeenLongEnough) {
  // Every primitive: aliased lines (sorted segments) and 1-pixel points (buckets shifted by the pan),
  // anti-aliased lines and discs (footprints evaluated relative to the scene's anchor, so a
  // whole-pixel pan changes no float in them), at pan speeds that alias with the level.
  struct Kind { const char* plot; float size; };
  const std::vector<Kind> kinds = {{"pcp", 0.0f}, {"splom", 1.0f}, {"pcp", 0.5f}, {"pcp", 1.0f}, {"pcp", 1.5f},
                                   {"pcp", 2.0f}, {"splom", 2.0f}, {"splom", 3.0f}, {"scatter", 5.5f}};
  for (const Kind& kind : kinds) {
  const bool aliased = kind.size == (std::string(kind.plot) == "pcp" ? 0.0f : 1.0f);
  Fixture f(flights_rows(aliased ? 20000 : 3000), spec_of(kind.plot, 240, 150, kind.size));
  for (auto [a, dx, dy] : std::vector<std::tuple<int, int, int>>{{2, 1, 0}, {2, 2, 1}, {3, 1, 0}, {3, 0, 2}, {4, 3, -2}}) {
    if (!aliased && a == 2 && dx == 1) continue;   // the other speeds alias more
    Amortizer world(rt(), f.pass, f.dt, f.scenes, PhaseAnchor::World);
    Camera cam;
    std::size_t checked = 0, bad = 0;
    for (int t = 0; t < 3 * a * a; ++t) {
      cam.pan(dx, dy);
      world.render(cam, a, Mode::Isotropic);
      if (!aliased && t < a * a) continue;
      auto out = world.accumulation();
      auto native = f.native(cam);
      for (int y = 0; y < 150; ++y)
        for (int x = 0; x < 240; ++x) {
          if (std::min(frames_in_view(x, t, dx, 240), frames_in_view(y, t, dy, 150)) < a * a) continue;
          ++checked;
          bad += out[y * 240 + x] != native[y * 240 + x];
        }
    }
    EXPECT_GT(checked, 10000u);
    EXPECT_EQ(bad, 0u) << kind.plot << " size " << kind.size << " a=" << a << " pan " << dx << "," << dy;
  }
  }
}

// 1-pixel points sorted by class at one camera draw, for whole-pixel pans of it, exactly the lattice
// frame of the panned scene from the table's rows: four level shapes (the native lattice too), every
// phase, a streamed table; the points counted per pixel in bins around the view (the default margin
// of a quarter), pans that bring points from beyond the bins into view (a zoomed camera's), and no
// bins at all (margin 0: sorted by lattice class).
TEST(Amortizer, PointBucketsDrawExactlyTheLatticeFrame) {
  Fixture f(flights_rows(20000), spec_of("splom", 211, 143, 1.0f));
  PointBuckets buckets(rt()), streamed_buckets(rt()), unbinned(rt());
  unbinned.set_bin_margin(0);
  // The same table streamed through the device in chunks of 3000 rows buckets the same points.
  DeviceTable streamed = upload_table(rt(), f.table, {3000 * f.table.columns.size() * sizeof(float), 0});
  ASSERT_TRUE(streamed.streamed);
  Camera rest, nudged, zoomed;
  rest.pan(3, -2);
  nudged.zoom_about(1.8, 105, 70);
  zoomed.zoom_about(2.5, 100, 70);
  for (const Camera& built : {rest, nudged, zoomed})
    for (auto [a, m] : std::vector<std::pair<int, Mode>>{{2, Mode::Isotropic}, {3, Mode::Horizontal}, {5, Mode::Vertical}, {1, Mode::Isotropic}}) {
      LevelShape shape = level_shape(a, m);
      ASSERT_TRUE(buckets.build(f.dt, f.scenes.build(built), built, shape));
      // Bins serve every level shape; class buckets only their own.
      ASSERT_TRUE(buckets.bins_apply(f.scenes.build(built)));
      EXPECT_TRUE(buckets.serves(built, LevelShape{4, 4}));
      EXPECT_FALSE(unbinned.bins_apply(f.scenes.build(built)));
      ASSERT_TRUE(streamed_buckets.build(streamed, f.scenes.build(built), built, shape));
      ASSERT_TRUE(unbinned.build(f.dt, f.scenes.build(built), built, shape));
      EXPECT_FALSE(unbinned.serves(built, LevelShape{4, 4}));
      EXPECT_GT(buckets.entries(), 50000u);
      EXPECT_EQ(streamed_buckets.entries(), buckets.entries());
      EXPECT_EQ(streamed_buckets.binned(), buckets.binned());
      EXPECT_EQ(unbinned.binned(), 0u);
      // At rest every point is in view, so in the bins; zoomed, many lie beyond them.
      // Nudged, most are binned and the few beyond move to a buffer of their own (the pans below
      // draw them from it).
      const std::size_t beyond = buckets.entries() - buckets.binned();
      if (built.zoom == 1.0) {
        EXPECT_EQ(beyond, 0u);
        EXPECT_EQ(buckets.entry_bytes(), 0u);
      } else if (built.zoom == nudged.zoom) {
        EXPECT_GT(beyond, 1000u);
        EXPECT_LT(beyond, buckets.entries() / 2);
        EXPECT_EQ(buckets.entry_bytes(), beyond * 4);
      } else {
        EXPECT_LT(buckets.binned(), buckets.entries() * 3 / 4);
        EXPECT_EQ(buckets.entry_bytes(), buckets.entries() * 4);
      }
      EXPECT_GT(buckets.binned(), buckets.entries() / 10);
      for (auto [dx, dy] : std::vector<std::pair<int, int>>{{0, 0}, {-7, 5}, {-90, 60}, {150, -41}}) {
        Camera cam = built;
        cam.pan(dx, dy);
        ASSERT_TRUE(buckets.serves(cam, shape));
        const Scene scene = f.scenes.build(cam);
        for (auto [px, py] : sampling_sequence(shape.ax, shape.ay)) {
          Lattice lat = frame_lattice(211, 143, shape, px, py);
          const auto want = f.pass.render(f.dt, scene, lat);
          std::vector<std::uint64_t> got((std::size_t)lat.low_w * lat.low_h);
          for (PointBuckets* b : {&buckets, &streamed_buckets, &unbinned}) {
            const cl::Buffer& u = b->render(f.pass, cam, lat);
            rt().queue().enqueueReadBuffer(u, CL_TRUE, 0, got.size() * 8, got.data());
            EXPECT_EQ(count_diff(got, want), 0u) << (b == &buckets ? "" : b == &unbinned ? "unbinned " : "streamed ")
                                                 << a << " " << px << "," << py << " pan " << dx << "," << dy;
          }
        }
      }
      Camera z = built;
      z.zoom_about(1.1, 50, 50);
      EXPECT_FALSE(buckets.serves(z, shape));
    }
}

// A scatter's bins, at a zoom that leaves most points beyond them, for pans that bring them in
// and take the bins out of view: a = 4 and the native lattice, against the frames from the rows.
TEST(Amortizer, ScatterBinsDrawExactlyTheLatticeFrame) {
  Fixture f(flights_rows(20000), spec_of("scatter", 197, 131, 1.0f));
  PointBuckets buckets(rt());
  Camera built;
  built.zoom_about(3.0, 60, 90);
  ASSERT_TRUE(buckets.build(f.dt, f.scenes.build(built), built, LevelShape{4, 4}));
  EXPECT_GT(buckets.binned(), 200u);
  EXPECT_LT(buckets.binned(), buckets.entries() / 2);
  for (auto [dx, dy] : std::vector<std::pair<int, int>>{{0, 0}, {37, -12}, {-250, 180}, {400, -300}}) {
    Camera cam = built;
    cam.pan(dx, dy);
    const Scene scene = f.scenes.build(cam);
    for (LevelShape shape : {LevelShape{4, 4}, LevelShape{1, 1}})
      for (auto [px, py] : sampling_sequence(shape.ax, shape.ay)) {
        const Lattice lat = frame_lattice(197, 131, shape, px, py);
        const auto want = f.pass.render(f.dt, scene, lat);
        std::vector<std::uint64_t> got(want.size());
        rt().queue().enqueueReadBuffer(buckets.render(f.pass, cam, lat), CL_TRUE, 0, got.size() * 8, got.data());
        EXPECT_EQ(count_diff(got, want), 0u) << shape.ax << " " << px << "," << py << " pan " << dx << "," << dy;
        std::uint64_t sum = 0;
        for (std::uint64_t v : want) sum += v;
        if (dx == 37 && shape.ax == 1) {
          EXPECT_GT(sum, 0u);   // the comparison sees points
        }
      }
  }
}

// Zoomed far in (2000x at 197x131: 394000 x 262000 pixels), most points lie beyond the buckets'
// 16-bit entry range. They are left out (a pan the buckets serve, under 16384 pixels, cannot bring
// one into view) where the build failed, and every frame counted every row again to fail again.
// The few beyond the bins, or in a class, are drawn straight into U. The frames of pans up to the
// largest served equal the frames from the rows, binned and not, a = 3 and native.
TEST(Amortizer, PointBucketsServeAViewZoomedFarIn) {
  std::mt19937 rng(3);
  std::normal_distribution<float> near(500.0f, 0.05f);
  std::uniform_real_distribution<float> wide(0.0f, 1000.0f);
  Table t;
  t.rows = 20000;
  t.columns = {Column{"distance", {}, {}}, Column{"delay", {}, {}}};
  for (std::size_t r = 0; r < t.rows; ++r)
    for (Column& c : t.columns) c.values.push_back(r < 2 ? 1000.0f * (float)r : r % 20 == 0 ? near(rng) : wide(rng));
  Fixture f(t, spec_of("scatter", 197, 131, 1.0f));
  PointBuckets binned(rt()), unbinned(rt());
  unbinned.set_bin_margin(0);
  Camera built;
  built.zoom_about(2000, 98.5, 65.5);   // (500, 500)
  const Scene scene = f.scenes.build(built);
  for (PointBuckets* b : {&binned, &unbinned})
    for (LevelShape shape : {LevelShape{3, 3}, LevelShape{1, 1}}) {
      ASSERT_TRUE(b->build(f.dt, scene, built, shape));
      EXPECT_LT(b->entries(), 20000u / 2);   // most are beyond the entry range
      EXPECT_GT(b->entries(), 0u);
      std::size_t seen = 0;
      for (auto [dx, dy] : std::vector<std::pair<int, int>>{{0, 0}, {16383, 0}, {-16383, 9000}, {300, -16383}, {-5000, -7000}}) {
        Camera cam = built;
        cam.pan(dx, dy);
        ASSERT_TRUE(b->serves(cam, shape));
        const Scene panned = f.scenes.build(cam);
        for (auto [px, py] : sampling_sequence(shape.ax, shape.ay)) {
          const Lattice lat = frame_lattice(197, 131, shape, px, py);
          const auto want = f.pass.render(f.dt, panned, lat);
          std::vector<std::uint64_t> got(want.size());
          rt().queue().enqueueReadBuffer(b->render(f.pass, cam, lat), CL_TRUE, 0, got.size() * 8, got.data());
          EXPECT_EQ(count_diff(got, want), 0u) << (b == &binned ? "binned " : "") << shape.ax << " " << px << ","
                                               << py << " pan " << dx << "," << dy;
          for (std::uint64_t v : want) seen += v / AT_WEIGHT_ONE;
        }
      }
      EXPECT_GT(seen, 100u);   // the comparisons see points
      Camera far = built;
      far.pan(16384, 0);
      EXPECT_FALSE(b->serves(far, shape));
    }
}

// Zoomed so far that a vertex lies beyond the entry range, a build fails; one at a pan that leaves
// such a vertex beyond fails without reading the rows again (every frame of a zoomed PCP did), and
// one at a pan that brings every vertex in range sorts them, and its frames are exact.
TEST(Amortizer, SegmentBucketsRememberAViewTheyCannotHold) {
  Fixture f(flights_rows(3000), spec_of("pcp", 211, 143, 0.0f));
  SegmentBuckets buckets(rt());
  Camera top;
  top.zoom_about(400, 105, 0);   // the vertices lie 0 .. 54000 pixels down
  // The table of each scene's view columns (Scene::view_table, where its view needs them).
  auto table = [&](const Scene& s) -> const DeviceTable& { return f.pass.table_for(f.dt, s); };
  const Scene ts = f.scenes.build(top);
  EXPECT_FALSE(buckets.build(table(ts), ts, top));
  EXPECT_EQ(buckets.count_passes(), 1u);
  Camera near = top;
  near.pan(0, -5000);   // up to 49000
  const Scene ns = f.scenes.build(near);
  EXPECT_FALSE(buckets.build(table(ns), ns, near));
  EXPECT_EQ(buckets.count_passes(), 1u);
  Camera fits = top;
  fits.pan(0, -22000);   // -22000 .. 32000
  const Scene scene = f.scenes.build(fits);
  ASSERT_TRUE(buckets.build(table(scene), scene, fits));
  EXPECT_EQ(buckets.count_passes(), 2u);
  for (const Lattice& lat : {native_lattice(211, 143), frame_lattice(211, 143, {2, 2}, 1, 0)}) {
    const auto want = f.pass.render(f.dt, scene, lat);   // from the rows (the twin walks 50000-pixel segments)
    std::vector<std::uint64_t> got(want.size());
    rt().queue().enqueueReadBuffer(buckets.render(f.pass, scene, fits, lat), CL_TRUE, 0, got.size() * 8, got.data());
    EXPECT_EQ(count_diff(got, want), 0u);
    std::uint64_t sum = 0;
    for (std::uint64_t v : want) sum += v;
    EXPECT_GT(sum, 0u);   // the comparison sees lines
  }
  // Another scene forgets the failure.
  buckets.invalidate();
  EXPECT_FALSE(buckets.build(table(ns), ns, near));
  EXPECT_EQ(buckets.count_passes(), 3u);
  // A scene of view columns with the builder's table is a caller's error, not a read past the table.
  EXPECT_THROW(buckets.build(f.dt, scene, fits), std::logic_error);
}

TEST(Amortizer, SegmentBucketsDrawExactlyTheLatticeFrame) {
  // Width-0 PCP segments sorted by (pair, dy) at one camera draw, for whole-pixel pans of it, exactly
  // the twin's lattice frame of the panned scene: every phase of four shapes (the native lattice
  // included), pans that push segments over the image's edges (the clipped fallback) and the axes
  // out of it, a zoomed camera, a streamed table, and a pass without hit lists.
  Fixture f(flights_rows(20000), spec_of("pcp", 211, 143, 0.0f));
  RasterConfig no_lists;
  no_lists.hit_list_max = 0;
  RasterPass plain(rt(), no_lists);
  SegmentBuckets buckets(rt()), streamed_buckets(rt());
  DeviceTable streamed = upload_table(rt(), f.table, {3000 * f.table.columns.size() * sizeof(float), 0});
  ASSERT_TRUE(streamed.streamed);
  Camera rest, zoomed;
  rest.pan(3, -2);
  zoomed.zoom_about(2.5, 100, 70);
  std::size_t frames = 0;
  for (const Camera& built : {rest, zoomed}) {
    ASSERT_TRUE(buckets.build(f.dt, f.scenes.build(built), built));
    ASSERT_TRUE(streamed_buckets.build(streamed, f.scenes.build(built), built));
    EXPECT_GT(buckets.segments(), 50000u);
    EXPECT_EQ(streamed_buckets.segments(), buckets.segments());
    for (auto [dx, dy] : std::vector<std::pair<int, int>>{{0, 0}, {-7, 5}, {0, 60}, {11, -90}, {150, 0}}) {
      Camera cam = built;
      cam.pan(dx, dy);
      ASSERT_TRUE(buckets.serves(cam));
      const Scene scene = f.scenes.build(cam);
      for (LevelShape shape : {LevelShape{3, 3}, LevelShape{4, 1}, LevelShape{1, 5}, LevelShape{1, 1}})
        for (auto [px, py] : sampling_sequence(shape.ax, shape.ay)) {
          const Lattice lat = frame_lattice(211, 143, shape, px, py);
          const auto want = raster_cpu(f.table, scene, lat);
          std::vector<std::uint64_t> got((std::size_t)lat.low_w * lat.low_h);
          for (auto [b, pass, name] : {std::tuple{&buckets, &f.pass, "lists"}, std::tuple{&streamed_buckets, &f.pass, "streamed"},
                                       std::tuple{&buckets, &plain, "no lists"}}) {
            const cl::Buffer& u = b->render(*pass, scene, cam, lat);
            rt().queue().enqueueReadBuffer(u, CL_TRUE, 0, got.size() * 8, got.data());
            ASSERT_EQ(count_diff(got, want), 0u) << name << " zoom " << built.zoom << " pan " << dx << "," << dy << " "
                                                 << shape.ax << "x" << shape.ay << " phase " << px << "," << py;
          }
          ++frames;
        }
    }
    Camera other = built;
    other.zoom_about(1.1, 50, 50);
    EXPECT_FALSE(buckets.serves(other));
    other = built;
    other.pan(0.5, 0);
    EXPECT_FALSE(buckets.serves(other));
  }
  EXPECT_EQ(frames, 2u * 5 * (9 + 4 + 5 + 1));
  // Anti-aliased lines are not bucketed.
  Fixture aa(flights_rows(2000), spec_of("pcp", 211, 143, 1.5f));
  EXPECT_FALSE(buckets.build(aa.dt, aa.scenes.build({}), Camera{}));
}

TEST(Amortizer, CameraPathsMatchTheTwinSequenceFrameByFrame) {
  // Every frame of a camera path (still, whole-pixel pans both ways, a fractional pan, zooms, level
  // and mode changes, a refresh) against the CPU twins run in screen coordinates with ping-pong
  // buffers: the lattice frame by raster_cpu, then reconstruct_cpu. Values and world positions
  // bit for bit, every pixel, including the strips a pan exposes: the device's ring buffer, in-place
  // updates and lattice-only writes must be invisible. Lines (sorted segments) and points (buckets).
  struct Step { int frames; double dx, dy, zoom; int level; Mode mode; bool refresh; };
  const std::vector<Step> path = {
      {12, 0, 0, 1, 3, Mode::Isotropic, false},  {15, 2, 0, 1, 3, Mode::Isotropic, false},
      {10, -1, 3, 1, 3, Mode::Isotropic, false}, {10, 0, 0, 1, 3, Mode::Isotropic, false},
      {2, 0.5, 0, 1, 3, Mode::Isotropic, false}, {9, 0, -2, 1, 3, Mode::Isotropic, false},
      {3, 0, 0, 1.05, 3, Mode::Isotropic, false}, {12, 1, 1, 1, 2, Mode::Horizontal, false},
      {6, 0, 0, 1, 4, Mode::Vertical, false},     {1, 0, 0, 1, 4, Mode::Vertical, true},
      {20, -3, 0, 1, 4, Mode::Isotropic, false}};
  for (ReconRule rule : {ReconRule::Paper, ReconRule::Robust})
  for (auto [kind, size] : std::vector<std::pair<const char*, float>>{{"pcp", 0.0f}, {"splom", 1.0f}}) {
    const int W = 157, H = 101;
    Fixture f(flights_rows(5000), spec_of(kind, W, H, size));
    Amortizer am(rt(), f.pass, f.dt, f.scenes);
    am.set_rule(rule);
    const float inf = std::numeric_limits<float>::infinity();
    std::vector<std::uint64_t> a((std::size_t)W * H, 0);
    std::vector<WorldPos> ap((std::size_t)W * H, WorldPos{inf, inf});
    std::vector<float> as((std::size_t)W * H, 0.0f);
    Camera cam, prev;
    bool history = false;
    int frame = 0;
    for (const Step& st : path)
      for (int k = 0; k < st.frames; ++k, ++frame) {
        if (st.refresh) {
          am.refresh();
          history = false;
        }
        cam.zoom_about(st.zoom, 60, 40);
        cam.pan(st.dx, st.dy);
        const FrameInfo info = am.render(cam, st.level, st.mode);
        const Lattice lat = frame_lattice(W, H, level_shape(st.level, st.mode), info.phase_x, info.phase_y);
        const auto u = raster_cpu(f.table, f.scenes.build(cam), lat);
        ReconParams p{};
        p.lat = lat;
        const double zs = 1.0 / cam.zoom, r = prev.zoom / cam.zoom;
        p.world_sx = p.world_sy = (float)zs;
        p.world_ox = (float)(-cam.off_x * zs);
        p.world_oy = (float)(-cam.off_y * zs);
        p.prev_sx = p.prev_sy = (float)r;
        p.prev_ox = (float)(prev.off_x - r * cam.off_x);
        p.prev_oy = (float)(prev.off_y - r * cam.off_y);
        p.history = history ? 1 : 0;
        p.rule = (int)rule;
        p.scale_tol = Amortizer::kScaleTolerance;
        p.clamp = 1;
        std::vector<std::uint64_t> b;
        std::vector<WorldPos> bp;
        std::vector<float> bs;
        reconstruct_cpu(u, a, ap, as, p, b, bp, bs);
        a = std::move(b);
        ap = std::move(bp);
        as = std::move(bs);
        history = true;
        prev = cam;
        ASSERT_EQ(count_diff(am.accumulation(), a), 0u) << rule_name(rule) << " " << kind << " frame " << frame;
        ASSERT_FALSE(info.change_detected) << rule_name(rule) << " " << kind << " frame " << frame;
        const auto pos = am.world_positions();
        ASSERT_EQ(std::memcmp(pos.data(), ap.data(), pos.size() * sizeof(WorldPos)), 0) << kind << " frame " << frame;
        ASSERT_TRUE(am.coverage() == to_coverage(a)) << kind << " frame " << frame;
      }
  }
}

TEST(Amortizer, PanWithScreenAnchoredPhaseNeverSamplesSomeColumns) {
  // The paper's phase, fixed to the screen: at a = 2 and 1 px per frame, the sampled world columns
  // are x - t with x = i(t), so one parity of world columns is never sampled while the pan lasts.
  Fixture f(flights_rows(20000), spec_of("pcp", 240, 150, 0.0f));
  Amortizer screen(rt(), f.pass, f.dt, f.scenes, PhaseAnchor::Screen);
  Camera cam;
  std::size_t bad = 0;
  for (int t = 0; t < 24; ++t) {
    cam.pan(1, 0);
    screen.render(cam, 2, Mode::Isotropic);
    if (t < 20) continue;
    auto out = screen.accumulation();
    auto native = f.native(cam);
    bad += count_diff(out, native);
  }
  EXPECT_GT(bad, 1000u);
}

TEST(Amortizer, NativeLevelOneIsTheNativeRenderAndTheNextLevelStartsAfresh) {
  // --amort auto's level 1: the native render copied, no reconstruction, no history kept: the next
  // level-4 frame is a first frame (blocks, not the native view), exact again a cycle later.
  Fixture f(flights_rows(20000), spec_of("scatter", 120, 80, 1.0f));
  Amortizer am(rt(), f.pass, f.dt, f.scenes), kept(rt(), f.pass, f.dt, f.scenes);
  am.set_native_level_one(true);
  Camera cam;
  cam.pan(3, -2);
  // Panned frames, the two amortizers drawing through one pass in turn: a native frame's U becomes
  // am's history (RasterPass::exchange_u) and the next frame is drawn into the history's old buffer.
  for (int t = 0; t < 4; ++t) {
    cam.pan(t, -2 * t);
    am.render(cam, 1, Mode::Isotropic);
    kept.render(cam, 1, Mode::Isotropic);
    ASSERT_EQ(count_diff(am.accumulation(), f.native(cam)), 0u) << t;
    ASSERT_EQ(count_diff(kept.accumulation(), f.native(cam)), 0u) << t;
  }
  am.render(cam, 4, Mode::Isotropic);
  kept.render(cam, 4, Mode::Isotropic);
  EXPECT_GT(count_diff(am.accumulation(), f.native(cam)), 100u);   // no history: a first frame
  EXPECT_EQ(count_diff(kept.accumulation(), f.native(cam)), 0u);   // the level-1 history kept: exact
  for (int t = 1; t < 16; ++t) am.render(cam, 4, Mode::Isotropic);
  EXPECT_EQ(count_diff(am.accumulation(), f.native(cam)), 0u);
}

TEST(Amortizer, ZoomStaysFiniteAndConvergesAfterTheCameraStops) {
  Fixture f(flights_rows(20000), spec_of("splom", 300, 200, 1.0f));
  Amortizer am(rt(), f.pass, f.dt, f.scenes);
  Camera cam;
  const int a = 3;
  for (int t = 0; t < 12; ++t) {
    cam.zoom_about(1.03, 120, 80);
    am.render(cam, a, Mode::Isotropic);
    auto out = am.accumulation();
    auto native = f.native(cam);
    double so = 0, sn = 0;
    for (std::size_t i = 0; i < out.size(); ++i) { so += (double)out[i]; sn += (double)native[i]; }
    EXPECT_NEAR(so / sn, 1.0, 0.35) << "frame " << t;   // the same image in kind: mass close to native
    for (auto p : am.world_positions()) ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y));
  }
  for (int t = 0; t < a * a; ++t) am.render(cam, a, Mode::Isotropic);
  EXPECT_EQ(count_diff(am.accumulation(), f.native(cam)), 0u);
}

// Float64 data whose float32 offsets are inexact (fractional Unix times), amortized deep into it:
// one second of a day on 320 pixels (the range), zoomed 144 times by the camera about noon (in all
// a zoom of 1.2e7 into the day), then panned by whole pixels. After a cycle at rest every pixel is
// the native render's, and the native render is Datashader's rule on the doubles, point buckets and
// view columns (raster/layout.h view_column) rebuilt as the view moves.
TEST(Amortizer, FractionalTimesZoomedDeepConvergeToDatashadersCells) {
  std::vector<std::vector<double>> v;
  const Table t = test::fractional_times_table(30000, &v);
  const int W = 320, H = 48;
  const double lo = 1700043200.0 - 0.5, hi = 1700043200.0 + 0.5;
  PlotSpec spec;
  spec.columns = {"t", "t2"};
  spec.x_range = spec.y_range = {{lo, hi}};
  spec.width = W;
  spec.height = H;
  Fixture f(t, spec);
  Amortizer am(rt(), f.pass, f.dt, f.scenes);
  auto reference = [&](const Camera& c) {
    const long long ax = std::llround(c.off_x), nx = std::llround(c.zoom * W + c.off_x) - ax;
    const long long ay = std::llround(c.off_y), ny = std::llround(c.zoom * H + c.off_y) - ay;
    return test::ds_scatter(v[0], v[2], lo, hi, nx, ax, lo, hi, ny, ay, W, H);
  };
  Camera cam;
  const int a = 4;
  auto check = [&](const char* what) {
    for (int k = 0; k < a * a; ++k) am.render(cam, a, Mode::Isotropic);
    const auto native = f.native(cam);
    EXPECT_EQ(count_diff(am.accumulation(), native), 0u) << what;
    const auto ref = reference(cam);
    EXPECT_EQ(count_diff(native, ref), 0u) << what;
    std::uint64_t points = 0;
    for (auto c : ref) points += c / AT_WEIGHT_ONE;
    EXPECT_GT(points, 100u) << what;
    EXPECT_TRUE(am.scene().view_table) << what;
  };
  check("at rest");
  for (int k = 0; k < 2; ++k) {
    cam.zoom_about(12.0, 160.0, 24.0);
    am.render(cam, a, Mode::Isotropic);
  }
  check("zoomed 144 times");
  const long sorts = am.sorts();
  for (int k = 0; k < 40; ++k) {
    cam.pan(3, -2);
    am.render(cam, a, Mode::Isotropic);
  }
  check("panned");
  EXPECT_GT(am.sorts(), sorts - 1);
}

TEST(Amortizer, ZoomingFramesReadTheRowsAndTheSortWaitsForTheZoomToSettle) {
  // While the zoom changes every frame a sort would serve one frame: the frames read the table's
  // rows, the same bits as an amortizer that sorts at every zoom, and the sort comes once the zoom
  // has held for one frame (then pans and still frames keep it). The first frame sorts at once.
  for (auto [kind, size] : std::vector<std::pair<const char*, float>>{{"pcp", 0.0f}, {"splom", 1.0f}}) {
    Fixture f(flights_rows(5000), spec_of(kind, 161, 97, size));
    Amortizer lazy(rt(), f.pass, f.dt, f.scenes), eager(rt(), f.pass, f.dt, f.scenes);
    eager.set_eager_sort(true);
    Camera cam;
    long frame = 0;
    auto both = [&](const Camera& c) {
      lazy.render(c, 3, Mode::Isotropic);
      eager.render(c, 3, Mode::Isotropic);
      ASSERT_EQ(count_diff(lazy.accumulation(), eager.accumulation()), 0u) << kind << " frame " << frame;
      ++frame;
    };
    for (int t = 0; t < 8; ++t) {
      cam.zoom_about(t % 2 ? 1.02 : 1.0 / 1.03, 70, 40);
      both(cam);
    }
    EXPECT_EQ(lazy.sorts(), 1) << kind << ": the first frame only";
    EXPECT_EQ(eager.sorts(), 8) << kind;
    both(cam);   // the zoom held: sorted now
    EXPECT_EQ(lazy.sorts(), 2) << kind;
    for (int t = 0; t < 10; ++t) {
      cam.pan(t < 5 ? 1 : 0, 0);
      both(cam);
    }
    EXPECT_EQ(lazy.sorts(), 2) << kind;
    EXPECT_EQ(count_diff(lazy.accumulation(), f.native(cam)), 0u) << kind;
  }
}

TEST(Amortizer, LevelChangeKeepsHistoryAndRefreshDropsIt) {
  Fixture f(flights_rows(20000), spec_of("pcp", 200, 120, 0.0f));
  const auto native = f.native();
  Amortizer am(rt(), f.pass, f.dt, f.scenes);
  for (int t = 0; t < 16; ++t) am.render({}, 4, Mode::Isotropic);
  ASSERT_EQ(count_diff(am.accumulation(), native), 0u);
  am.render({}, 2, Mode::Horizontal);   // a new level: the converged history stays
  EXPECT_EQ(count_diff(am.accumulation(), native), 0u);
  am.refresh();
  am.render({}, 4, Mode::Isotropic);
  EXPECT_GT(count_diff(am.accumulation(), native), 1000u);
}

// --color-by, amortized: one amortizer per category, each its category's rows only, the same phases.
// At rest after a cycle, and after whole-pixel pans and a cycle at rest, every category is its own
// native render, bit for bit (a part that drew every row, or another category's, would not be).
TEST(Amortizer, CategoriesConvergeEachToItsNativeRenderAndPanExactly) {
  Table t = flights_rows(6000);
  Column cat;
  cat.name = "group";
  cat.categories = {"a", "b", "c"};
  std::vector<float> codes(t.rows);
  for (std::size_t r = 0; r < t.rows; ++r)   // by origin, so each category has its own shape
    codes[r] = r % 97 == 0 ? std::nanf("") : (float)((int)t.columns[4].data()[r] % 3);
  cat.values = codes;
  cat.exact = true;
  t.columns.push_back(std::move(cat));
  const int column = (int)t.columns.size() - 1;
  for (auto [kind, size] : std::vector<std::pair<const char*, float>>{{"scatter", 1}, {"splom", 2.5f}, {"pcp", 0}, {"pcp", 1.5f}}) {
    Fixture f(t, spec_of(kind, 150, 100, size));
    CategoryAmortizer am(rt(), f.pass, f.dt, f.scenes, column, 3, "group");
    ASSERT_EQ(am.size(), 3u);
    const int a = 3;
    Camera cam;
    auto check = [&](const char* when) {
      const auto parts = am.accumulation();
      std::vector<std::uint64_t> sum(parts[0].size(), 0);
      for (int k = 0; k < 3; ++k) {
        const auto want = f.pass.render(f.dt, f.scenes.build(cam), native_lattice(150, 100), column, (float)k);
        EXPECT_EQ(count_diff(parts[k], want), 0u) << kind << " " << size << " category " << k << " " << when;
        EXPECT_GT(count_diff(want, f.native(cam)), 100u) << kind;   // a category is not the whole table
        for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += parts[k][i];
      }
      EXPECT_GT(count_diff(sum, f.native(cam)), 0u) << "rows without a category are drawn by no part";
      // The coverage read straight from the device (unrotated), with the total from the summed fixed point.
      std::vector<float> total;
      const auto cov = am.coverage(&total);
      EXPECT_TRUE(total == to_coverage(sum)) << when;
      for (int k = 0; k < 3; ++k) EXPECT_TRUE(cov[k] == to_coverage(parts[k])) << k << " " << when;
    };
    for (int i = 0; i < a * a; ++i) am.render(cam, a, Mode::Isotropic);
    check("at rest");
    for (int i = 0; i < 5; ++i) {
      cam.pan(2, -1);
      am.render(cam, a, Mode::Isotropic);
    }
    for (int i = 0; i < a * a; ++i) am.render(cam, a, Mode::Isotropic);
    check("after a pan");
  }
  // Too many categories for the device's memory: refused, naming the column.
  Fixture f(t, spec_of("scatter", 150, 100, 1));
  try {
    CategoryAmortizer big(rt(), f.pass, f.dt, f.scenes, column, ((std::size_t)1 << 40) / (150 * 100 * Amortizer::kBytesPerPixel), "group");
    ADD_FAILURE() << "accepted categories past the device's memory";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--color-by 'group'"), std::string::npos) << e.what();
  }
}

// A category's 1-pixel points are bucketed from its rows in category order: every frame equals the
// frame drawn from the table's rows filtered to the category (bucket_points off), at rest, under
// whole-pixel pans and after a zoom, for a scatter and a SPLOM; an empty category draws nothing.
TEST(Amortizer, CategoryPointsFromBucketsEqualTheFilteredRowsFrames) {
  Table t = flights_rows(6000);
  Column cat;
  cat.name = "group";
  cat.categories = {"a", "b", "c", "d"};   // "d": no rows
  std::vector<float> codes(t.rows);
  for (std::size_t r = 0; r < t.rows; ++r)
    codes[r] = r % 89 == 0 ? std::nanf("") : (float)((int)t.columns[4].data()[r] % 3);
  cat.values = codes;
  t.columns.push_back(std::move(cat));
  const int column = (int)t.columns.size() - 1;
  for (const char* kind : {"scatter", "splom"}) {
    Fixture f(t, spec_of(kind, 150, 100, 1.0f));
    for (int k = 0; k < 4; ++k) {
      Amortizer bucketed(rt(), f.pass, f.dt, f.scenes), rows(rt(), f.pass, f.dt, f.scenes, PhaseAnchor::World, false);
      bucketed.set_category(column, (float)k);
      rows.set_category(column, (float)k);
      Camera cam;
      std::size_t lit = 0;
      for (int i = 0; i < 40; ++i) {
        if (i >= 10 && i < 15) cam.pan(2, -1);
        if (i == 20) cam.zoom_about(1.25, 40, 60);
        bucketed.render(cam, 3, Mode::Isotropic);
        rows.render(cam, 3, Mode::Isotropic);
        const auto got = bucketed.accumulation();
        EXPECT_EQ(count_diff(got, rows.accumulation()), 0u) << kind << " category " << k << " frame " << i;
        lit = 0;
        for (auto v : got) lit += v != 0;
      }
      EXPECT_EQ(rows.sorts(), 0) << kind;
      if (k < 3) {
        EXPECT_EQ(bucketed.sorts(), 2) << kind << " category " << k << ": sorted at the first camera and the zoom";
        EXPECT_GT(lit, 200u) << kind << " " << k;
      } else {
        EXPECT_EQ(bucketed.sorts(), 0) << kind;
        EXPECT_EQ(lit, 0u) << kind;
      }
    }
  }
}

TEST(CameraPath, ParsesStepsAndRefusesNonsense) {
  auto steps = parse_camera_path(R"([{"frames": 2}, {"frames": 3, "pan_px": [4, 0]}, {"frames": 1, "zoom": 2, "about_px": [10, 20]}])", "p.json", 100, 80);
  auto cams = camera_frames(steps);
  ASSERT_EQ(cams.size(), 6u);
  EXPECT_EQ(cams[1], Camera{});
  EXPECT_EQ(cams[4].off_x, 12.0);
  // zoom 2 about (10, 20): off' = 2 (off - p) + p.
  EXPECT_EQ(cams[5].zoom, 2.0);
  EXPECT_EQ(cams[5].off_x, 2 * (12.0 - 10) + 10);
  EXPECT_EQ(cams[5].off_y, 2 * (0.0 - 20) + 20);
  EXPECT_EQ(refresh_frames(steps), std::vector<bool>(6, false));
  // "refresh": the step's first frame only.
  const auto r = refresh_frames(parse_camera_path(R"([{"frames": 2}, {"frames": 3, "refresh": true}, {"frames": 1, "refresh": false}])",
                                                  "p.json", 100, 80));
  EXPECT_EQ(r, (std::vector<bool>{false, false, true, false, false, false}));
  for (std::string bad : {"[{\"frames\": 2, \"refresh\": 1}]", "[{\"frames\": 2", "{\"frames\": 2}", "[{\"frames\": -1}]", "[{\"frames\": 2, \"zoom\": 0}]",
                          "[{\"frames\": 2, \"zoom\": \"x\"}]", "[{\"frames\": 2, \"pan_px\": [1]}]",
                          "[{\"frames\": 1000000}]", "[{\"frames\": 2, \"spin\": 1}]", "[{\"frames\": 1.5}]",
                          "[{\"frames\": 2, \"zoom\": NaN}]", "[{\"frames\": 2, \"zoom\": 1e400}]",
                          "[{\"frames\": 2, \"pan_px\": [1e300, 0]}]", "[{\"frames\": 2, \"about_px\": [0, -1e7]}]",
                          "[{\"frames\": 60000, \"zoom\": 1.001}]", "[{\"frames\": 9, \"zoom\": 0.2}]",
                          "[{\"frames\": 99999}, {\"frames\": 2}]"}) {
    try {
      parse_camera_path(bad, "p.json", 100, 80);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("p.json"), std::string::npos) << e.what();
    }
  }
  // The zoom compounds: 2.8^13 = 6.6e5 stays within 1e6, 2.8^14 does not; the step and frame are named.
  EXPECT_NEAR(camera_frames(parse_camera_path(R"([{"frames": 13, "zoom": 2.8}])", "p.json", 100, 80)).back().zoom,
              std::pow(2.8, 13), 1e-6 * std::pow(2.8, 13));
  try {
    parse_camera_path(R"([{"frames": 3}, {"frames": 14, "zoom": 2.8}])", "p.json", 100, 80);
    ADD_FAILURE() << "accepted a zoom of 2.8^14";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("step 1: by its last frame (frame 16) the camera has zoomed in beyond 1000000x"),
              std::string::npos) << e.what();
  }
}

namespace {
std::size_t resident_bytes() {
  std::ifstream statm("/proc/self/statm");
  std::size_t pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * (std::size_t)sysconf(_SC_PAGESIZE);
}
// The bytes malloc has handed out and not had back, over all its arenas: what a leak grows, where
// resident memory also moves with what the arenas of the threads (line walking, shading) keep.
std::size_t heap_in_use_bytes() {
  const struct mallinfo2 mi = mallinfo2();
  return mi.uordblks + mi.hblkhd;
}
}  // namespace

TEST(Soak, BufferCountFollowsCreationAndRelease) {
  rt().queue().finish();
  const long before = rt().live_buffers();
  {
    cl::Buffer a = rt().buffer(CL_MEM_READ_WRITE, 1024), b = rt().buffer(CL_MEM_READ_ONLY, 16);
    EXPECT_EQ(rt().live_buffers(), before + 2);
    cl::Buffer c = a;   // a second reference is not a second buffer
    EXPECT_EQ(rt().live_buffers(), before + 2);
  }
  EXPECT_EQ(settled_live_buffers(rt(), before), before);
}

// 10,000 amortized frames: a PCP and a SPLOM (point buckets) taking turns every 500 frames, the
// camera panning by whole and fractional pixels and zooming in and out, the level changing every
// 37 frames (1..6) and the mode every 101, a refresh now and then. After a warm-up of 1,000 frames
// malloc's bytes in use stay within 0.5% (resident memory within 4%) and no more buffers are alive
// than during the warm-up; once the amortizers are gone, exactly the buffers alive before remain.
TEST(Soak, TenThousandFramesKeepMemoryAndBuffersFlat) {
  rt().queue().finish();
  const long buffers_before = rt().live_buffers();
  {
    Fixture pcp(flights_rows(3000), spec_of("pcp", 96, 64, 0.0f));
    Fixture splom(flights_rows(3000), spec_of("splom", 96, 64, 1.0f));
    Amortizer a_pcp(rt(), pcp.pass, pcp.dt, pcp.scenes), a_splom(rt(), splom.pass, splom.dt, splom.scenes);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> frac(-1.5, 1.5);
    Camera cam;
    int level = 2;
    Mode mode = Mode::Isotropic;
    long warm_buffers = 0;
    // Resident memory: the median of the first half's samples after the warm-up against the median
    // of the second's. (Run as a process of its own the heap can settle later than the warm-up,
    // 220-228 MiB at frame 1000 and 230 MiB at most in every run, and a sample can stand out by
    // 1-3 MiB: the two halves' largest samples differed by -0.6..+1.3% over runs of one build. A
    // leak keeps growing: 1 KiB a frame moves the second half's median by 4.4 MiB, 2%.)
    std::vector<std::size_t> rss_first, rss_second, heap_first, heap_second;
    std::size_t programs_warm = 0;
    const int frames = 10000, warm = 1000;
    for (int f = 0; f < frames; ++f) {
      if (f % 37 == 0) level = 1 + (int)(rng() % 6);
      if (f % 101 == 0) mode = (Mode)(rng() % 3);
      const int phase = f % 200;   // pan, pan by fractions, zoom in, zoom out, still
      if (phase < 40) cam.pan((int)(rng() % 5) - 2, (int)(rng() % 3) - 1);
      else if (phase < 80) cam.pan(frac(rng), frac(rng));
      else if (phase < 110) cam.zoom_about(1.02, 48, 32);
      else if (phase < 140) cam.zoom_about(1 / 1.02, 40, 30);
      Amortizer& a = (f / 500) % 2 == 0 ? a_pcp : a_splom;
      if (f % 977 == 0) a.refresh();
      a.render(cam, level, mode);
      if (f % 100 == 99) {
        // Counted against the warm-up's once the released buffers' frees have landed.
        const long live = settled_live_buffers(rt(), f >= warm ? warm_buffers : LONG_MAX);
        const std::size_t rss = resident_bytes(), heap = heap_in_use_bytes();
        if (f < warm) {
          warm_buffers = std::max(warm_buffers, live);
          programs_warm = rt().program_count();
        } else {
          EXPECT_LE(live, warm_buffers) << "frame " << f;
          (f < (warm + frames) / 2 ? rss_first : rss_second).push_back(rss);
          (f < (warm + frames) / 2 ? heap_first : heap_second).push_back(heap);
        }
      }
    }
    auto median = [](std::vector<std::size_t> v) {
      std::sort(v.begin(), v.end());
      return v.empty() ? std::size_t(0) : v[v.size() / 2];
    };
    const std::size_t rss0 = median(rss_first), rss_max = median(rss_second);
    EXPECT_GT(rss0, 0u);
    const std::size_t heap0 = median(heap_first), heap_max = median(heap_second);
    std::printf("soak: resident memory's median %.1f MiB in the first half after the warm-up, %.1f MiB in the second "
                "(%+.2f%%); heap in use %.2f / %.2f MiB (%+.2f%%); %ld buffers live\n",
                rss0 / 1048576.0, rss_max / 1048576.0, 100.0 * ((double)rss_max / rss0 - 1), heap0 / 1048576.0,
                heap_max / 1048576.0, heap0 ? 100.0 * ((double)heap_max / heap0 - 1) : 0.0, warm_buffers);
#if !defined(__SANITIZE_ADDRESS__)
    // (AddressSanitizer holds freed memory in quarantine; there LeakSanitizer checks the heap.)
    // The heap in use held within 0.01% over runs, resident memory within -2.5..+1.9% (the threads'
    // arenas): the heap is held to 0.5% (a leak of 1 KiB a frame grows it by 4.4 MiB, 5%), resident
    // memory to 4% for what the heap does not see (a driver's own mappings).
    EXPECT_LE((double)heap_max, 1.005 * heap0);
    EXPECT_LE((double)rss_max, 1.04 * rss0);
#endif
    EXPECT_EQ(rt().program_count(), programs_warm) << "no program is built after the warm-up";
  }
  EXPECT_EQ(settled_live_buffers(rt(), buffers_before), buffers_before);
}

namespace {
// A hard case (amort/cases.h) at a small size: both scenes keep the full table's ranges; scenes 3
// and 4 colour by the origin's and the destination's first letter.
struct CaseRun {
  Table full, filtered;
  DeviceTable dt, dt_f;
  std::unique_ptr<SceneBuilder> s0, s1, s2, l0, l1, l2;   // s2: size-changed (amort/cases.h)
  RasterPass pass;
  int cat_a, cat_b;
  CaseRun(const Table& t, PlotSpec spec, int a)
      : full(with_first_letters(with_first_letters(t, "origin", "region_a"), "destination", "region_b")),
        filtered(rows_at_or_below_median(full, "distance")), dt(upload_table(rt(), full)),
        dt_f(upload_table(rt(), filtered)), pass(rt()), cat_a((int)full.column_index("region_a")),
        cat_b((int)full.column_index("region_b")) {
    spec = case_spec(full, spec);
    PlotSpec low = spec;
    low.width /= a;
    low.height /= a;
    s0 = std::make_unique<SceneBuilder>(full, spec);
    s1 = std::make_unique<SceneBuilder>(filtered, spec);
    l0 = std::make_unique<SceneBuilder>(full, low);
    l1 = std::make_unique<SceneBuilder>(filtered, low);
    for (PlotSpec* p : {&spec, &low}) (p->kind == PlotKind::Pcp ? p->line_width : p->point_size) = p->kind == PlotKind::Pcp ? 1.0f : 2.0f;
    s2 = std::make_unique<SceneBuilder>(full, spec);
    l2 = std::make_unique<SceneBuilder>(full, low);
  }
  std::size_t ncat(int c) const { return full.columns[(std::size_t)c].categories.size(); }
  std::vector<CaseFrameScore> run(const std::string& name, int a) {
    const PlotSpec& s = s0->spec();
    ShadeOptions shading;
    shading.background = {0, 0, 0, 255};
    return run_case(rt(), pass,
                    {{&dt, s0.get()}, {&dt_f, s1.get()}, {&dt, s2.get()}, {&dt, s0.get(), cat_a, ncat(cat_a)},
                     {&dt, s0.get(), cat_b, ncat(cat_b)}},
                    {{&dt, l0.get()}, {&dt_f, l1.get()}, {&dt, l2.get()}, {&dt, l0.get(), cat_a, ncat(cat_a)},
                     {&dt, l0.get(), cat_b, ncat(cat_b)}},
                    case_path(name, s.width, s.height, a), a, shading);
  }
};
}  // namespace

TEST(Cases, RobustRuleStaysAtBilinearOrAboveAndBeatsThePaperWhereItFails) {
  // Every frame of the hard cases against the native render of the same frame (SSIM): the robust
  // rule never more than 0.005 below the bilinear upscale of the frame's low-resolution render,
  // and clearly above the paper's rule on the PCP zooms and the unannounced scene change, where the
  // paper's falls below bilinear; still endings converge exactly under both rules.
  const int a = 4;
  for (auto [kind, size] : std::vector<std::pair<const char*, float>>{{"scatter", 1.0f}, {"pcp", 0.0f}}) {
    CaseRun cr(flights_rows(20000), spec_of(kind, 240, 136, size), a);
    for (const std::string name : {"still", "zoom-in-5-offcentre", "zoom-out-5-offcentre", "fast-pan", "rows-filtered",
                                   "rows-appended", "size-changed", "level-change-moving", "level-change-early",
                                   "mode-change-moving", "resize", "color-by-changed", "color-by-changed-moving"}) {
      const auto scores = cr.run(name, a);
      double paper = 0, robust = 0;
      int paper_below = 0;
      for (const auto& s : scores) {
        EXPECT_GE(s.ssim[kRobust], s.ssim[kBilinear] - 0.005) << kind << " " << name << " frame " << s.frame;
        paper += s.ssim[kPaper];
        robust += s.ssim[kRobust];
        paper_below += s.ssim[kPaper] < s.ssim[kBilinear] - 0.005;
      }
      EXPECT_EQ(scores.back().ssim[kRobust], 1.0) << kind << " " << name;
      EXPECT_EQ(scores.back().ssim[kPaper], 1.0) << kind << " " << name;
      std::printf("%s %s: mean SSIM paper %.4f robust %.4f, paper frames below bilinear %d of %zu\n", kind, name.c_str(),
                  paper / scores.size(), robust / scores.size(), paper_below, scores.size());
      // (A size change is found by detection too, but lines of width 1 differ from aliased ones
      // little: both rules stay above bilinear there, robust 0.002 above the paper's.)
      const bool remedied = name == "zoom-in-5-offcentre" || name == "zoom-out-5-offcentre" ||
                            name == "rows-filtered" || name == "rows-appended";
      if (std::string(kind) == "pcp" && remedied) {
        EXPECT_GT(robust, paper + 0.01 * scores.size()) << kind << " " << name;
      }
      if (name == "level-change-moving") {
        // Frame 20 is at rest at level 4, frames 21-24 at rest at the same camera at level 2: the
        // bilinear baseline upscales from twice the resolution there; the amortized frames, exact
        // after 20 frames of whole-pixel pans, stay exact through the level change.
        const int at_rest = a * a + 4;
        EXPECT_GT(scores[at_rest + 1].ssim[kBilinear], scores[at_rest].ssim[kBilinear] + 0.005) << kind;
        for (int k = at_rest; k <= at_rest + 4; ++k) {
          EXPECT_EQ(scores[k].ssim[kRobust], 1.0) << kind << " frame " << k;
          EXPECT_EQ(scores[k].ssim[kPaper], 1.0) << kind << " frame " << k;
        }
      }
      if (name == "resize" || name == "color-by-changed") {
        // Exact before the change (whole-pixel pans, or still, for a cycle); a new size or colour-by
        // column starts a new view, whose history starts again (still at bilinear or above, above).
        const int change = a * a + 4;
        EXPECT_EQ(scores[change - 1].ssim[kRobust], 1.0) << kind << " " << name;
        EXPECT_LT(scores[change].ssim[kRobust], 0.99) << kind << " " << name;
        if (name == "resize") {
          EXPECT_GT(scores[change].ssim[kRobust], scores[change].ssim[kBilinear] + 0.01) << kind << " " << name;
        }
      }
      if ((std::string(kind) == "pcp" && name == "zoom-in-5-offcentre") || name == "rows-filtered") {
        EXPECT_GT(paper_below, 5) << kind << " " << name << ": the case no longer shows the paper rule's failure";
      }
    }
  }
}

TEST(Cases, LevelSixteenStaysAboveBilinearAndConverges) {
  // a = 16 (a cycle of 256 frames) on a 16 x 9 lattice of a 256 x 144 view, panning (3, -2) for 64
  // frames and then at rest: never below bilinear, exact after the cycle at rest.
  for (auto [kind, size] : std::vector<std::pair<const char*, float>>{{"scatter", 1.0f}, {"pcp", 0.0f}}) {
    CaseRun cr(flights_rows(20000), spec_of(kind, 256, 144, size), 4);
    const auto scores = cr.run("level-16", 4);
    ASSERT_EQ(scores.size(), 64u + 256u);
    for (const auto& s : scores)
      EXPECT_GE(s.ssim[kRobust], s.ssim[kBilinear] - 0.005) << kind << " frame " << s.frame;
    EXPECT_LT(scores[63].ssim[kRobust], 0.999) << kind << ": still converging after 64 of 256 frames";
    EXPECT_EQ(scores.back().ssim[kRobust], 1.0) << kind;
    EXPECT_EQ(scores.back().ssim[kPaper], 1.0) << kind;
  }
}

TEST(Amortizer, AStillFirstCycleByClassesEqualsTheFullInPlaceRule) {
  // A still camera's first cycle reconstructs only the lattice classes not sampled yet in the run
  // (run_still_classes); against the same frames with the full in-place rule on every pixel, frame by
  // frame: at rest, a level change mid-cycle, a whole-pixel pan, a mode change, an unannounced scene
  // change (robust: detected), both rules, points (buckets), discs and lines. Then the native render.
  const Table& t = flights_rows(20000);
  struct Step { double pan_x, pan_y; int a; Mode m; bool change; };
  const std::vector<Step> steps = {
      {0, 0, 3, Mode::Isotropic, false}, {0, 0, 3, Mode::Isotropic, false}, {0, 0, 3, Mode::Isotropic, false},
      {0, 0, 3, Mode::Isotropic, false}, {0, 0, 4, Mode::Isotropic, false}, {0, 0, 4, Mode::Isotropic, false},
      {0, 0, 4, Mode::Isotropic, false}, {2, -1, 4, Mode::Isotropic, false}, {0, 0, 4, Mode::Isotropic, false},
      {0, 0, 4, Mode::Isotropic, false}, {0, 0, 4, Mode::Vertical, false},  {0, 0, 4, Mode::Vertical, false},
      {0, 0, 4, Mode::Isotropic, false}, {0, 0, 4, Mode::Isotropic, false}, {0, 0, 4, Mode::Isotropic, true},
      {0, 0, 4, Mode::Isotropic, false}, {0, 0, 4, Mode::Isotropic, false}, {0, 0, 4, Mode::Isotropic, false}};
  std::size_t compared = 0;
  for (auto [kind, size] : std::vector<std::pair<const char*, float>>{{"scatter", 1}, {"splom", 1}, {"scatter", 3}, {"pcp", 0}, {"pcp", 1.5f}})
    for (ReconRule rule : {ReconRule::Robust, ReconRule::Paper}) {
      CaseRun cr(t, spec_of(kind, 176, 112, size), 4);
      Amortizer by_class(rt(), cr.pass, cr.dt, *cr.s0), full(rt(), cr.pass, cr.dt, *cr.s0);
      full.set_class_still(false);
      for (Amortizer* am : {&by_class, &full}) am->set_rule(rule);
      Camera cam;
      bool changed = false;
      for (std::size_t k = 0; k < steps.size(); ++k) {
        cam.pan(steps[k].pan_x, steps[k].pan_y);
        if (steps[k].change) {
          by_class.set_scene(cr.dt_f, *cr.s1);
          full.set_scene(cr.dt_f, *cr.s1);
          changed = true;
        }
        const FrameInfo a = by_class.render(cam, steps[k].a, steps[k].m);
        const FrameInfo b = full.render(cam, steps[k].a, steps[k].m);
        ASSERT_EQ(a.change_detected, b.change_detected);
        if (steps[k].change && rule == ReconRule::Robust) {
          EXPECT_TRUE(a.change_detected) << kind;
        }
        ASSERT_EQ(count_diff(by_class.accumulation(), full.accumulation()), 0u)
            << kind << " " << size << " " << rule_name(rule) << " frame " << k;
        ++compared;
      }
      EXPECT_GE(by_class.class_still_frames(), 6) << kind;
      EXPECT_EQ(full.class_still_frames(), 0);
      ASSERT_TRUE(changed);
      // The rest of the cycle at rest: the native render of the changed scene, bit for bit.
      for (int k = 0; k < 16; ++k) by_class.render(cam, 4, Mode::Isotropic);
      const auto native = cr.pass.render(cr.dt_f, cr.s1->build(cam), native_lattice(176, 112));
      EXPECT_EQ(count_diff(by_class.accumulation(), native), 0u) << kind << " " << rule_name(rule);
    }
  EXPECT_EQ(compared, 10 * steps.size());
}

TEST(Amortizer, ASceneChangeUnderAStillCameraIsDetectedAndClearsWithinACycle) {
  // Converged on the full table, then (unannounced) the filtered one: the robust rule's first frame
  // sees samples that differ from the pixels' own earlier ones and drops the history around them;
  // the paper's keeps showing rows that are gone. Both are exact within a cycle. Announced
  // (refresh), nothing needs detecting.
  const int a = 4;
  const Table& t = flights_rows(20000);
  CaseRun cr(t, spec_of("scatter", 200, 120, 1.0f), a);
  const auto native_f = cr.pass.render(cr.dt_f, cr.s1->build({}), native_lattice(200, 120));
  Amortizer paper(rt(), cr.pass, cr.dt, *cr.s0), robust(rt(), cr.pass, cr.dt, *cr.s0);
  paper.set_rule(ReconRule::Paper);
  for (int k = 0; k < a * a; ++k) {
    paper.render({}, a, Mode::Isotropic);
    EXPECT_FALSE(robust.render({}, a, Mode::Isotropic).change_detected);
  }
  paper.set_scene(cr.dt_f, *cr.s1);
  robust.set_scene(cr.dt_f, *cr.s1);
  std::vector<std::size_t> wrong_paper, wrong_robust;
  for (int k = 0; k < a * a; ++k) {
    EXPECT_FALSE(paper.render({}, a, Mode::Isotropic).change_detected);
    const FrameInfo info = robust.render({}, a, Mode::Isotropic);
    if (k == 0) {
      EXPECT_TRUE(info.change_detected);
    }
    wrong_paper.push_back(count_diff(paper.accumulation(), native_f));
    wrong_robust.push_back(count_diff(robust.accumulation(), native_f));
  }
  // Later frames of the cycle find more old samples (the first frame's lattice saw only some tiles).
  EXPECT_GE(robust.changes_detected(), 2);
  EXPECT_LT(robust.changes_detected(), a * a);
  for (int k = 2; k < a * a - 1; ++k) EXPECT_LT(wrong_robust[k], wrong_paper[k]) << "frame " << k;
  EXPECT_EQ(wrong_paper.back(), 0u);
  EXPECT_EQ(wrong_robust.back(), 0u);
  // Announced: refresh drops everything, the next frame is a first frame.
  Amortizer announced(rt(), cr.pass, cr.dt, *cr.s0);
  for (int k = 0; k < a * a; ++k) announced.render({}, a, Mode::Isotropic);
  announced.set_scene(cr.dt_f, *cr.s1);
  announced.refresh();
  EXPECT_FALSE(announced.render({}, a, Mode::Isotropic).change_detected);
  // A scene of another size is refused.
  PlotSpec other = cr.s1->spec();
  other.width = 100;
  const SceneBuilder small(cr.filtered, other);
  EXPECT_THROW(robust.set_scene(cr.dt_f, small), InputError);
}
