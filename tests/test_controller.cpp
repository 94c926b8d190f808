// The adaptive level controllers, fed with synthetic frame-time models: the paper's equations checked
// against a hand computation, settling, steadiness under noise, reaction to load changes, and the
// comparison of the two controllers on the same traces.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "amort/controller.h"
#include "host/error.h"

using namespace amortile;

TEST(PaperController, MatchesAHandComputationOfEquations7To12) {
  // Target 100 ms, k = 2, lambda = 0.1, p starts at 0.5. Worked by hand:
  //  f1 a=1 t=400: t_avg 400 > 100, t_exp = 400 * 0.5 = 200 (not below the target: t'_tgt = 100);
  //     |200 - 100| < |400 - 100| -> a = 2; t_avg_last = 400, a_last = 1.
  //  f2 a=2 t=160: cooldown (1 of 2 frames).
  //  f3 a=2 t=170: end of cooldown, t_avg = 165, p' = 165 / 400 = 0.4125 -> p = 0.4125;
  //     t_exp = 165 * 0.4125 = 68.0625 < 100: t'_tgt = 100 + 0.1 (165 - 68.0625) = 109.69375;
  //     |68.0625 - 109.69375| = 41.63 < |165 - 109.69375| = 55.31 -> a = 3; t_avg_last = 165.
  //  f4 a=3 t=95, f5 a=3 t=85: t_avg = 90, p' = 90 / 165 = 0.54545; t_avg < 100:
  //     t_exp = 90 / 0.54545 = 165 > 100: t'_tgt = 100 - 0.1 (90 - 165) = 107.5;
  //     |165 - 107.5| = 57.5 > |90 - 107.5| = 17.5 -> stay at 3.
  //  f6 a=3 t=90: t_avg = 90 (frames 4..6), no p update, same decision: stay.
  //  f7 a=3 t=40: t_avg = 77.5, t_exp = 77.5 * 165 / 90 = 142.083: t'_tgt = 100 + 0.1 * 64.583 = 106.458;
  //     |142.083 - 106.458| = 35.63 > |77.5 - 106.458| = 28.96 -> stay.
  //  f8 a=3 t=10: t_avg = 64, t_exp = 117.333: t'_tgt = 105.333; |12| < |41.33| -> a = 2; t_avg_last = 64.
  //  f9 a=2 t=86: cooldown.
  //  f10 a=2 t=86: t_avg = 86, a < a_last: p' = 64 / 86 = 0.744186; t_exp = 86 / p = 115.5625 > 100:
  //     t'_tgt = 100 - 0.1 (86 - 115.5625) = 102.95625; |12.61| < |16.96| -> a = 1 (with the leeway's
  //     sign flipped, t'_tgt = 97.04 and it would stay).
  ControllerParams p;
  p.target_ms = 100;
  p.cooldown = 2;
  p.max_level = 8;
  PaperController c(p);
  EXPECT_EQ(c.feed(400), 2);
  EXPECT_EQ(c.feed(160), 2);
  EXPECT_EQ(c.feed(170), 3);
  EXPECT_DOUBLE_EQ(c.prediction(), 0.4125);
  EXPECT_EQ(c.feed(95), 3);
  EXPECT_EQ(c.feed(85), 3);
  EXPECT_NEAR(c.prediction(), 90.0 / 165.0, 1e-12);
  EXPECT_EQ(c.feed(90), 3);
  EXPECT_DOUBLE_EQ(c.average(), 90.0);
  EXPECT_EQ(c.feed(40), 3);
  EXPECT_EQ(c.feed(10), 2);
  EXPECT_DOUBLE_EQ(c.average(), 64.0);
  EXPECT_EQ(c.feed(86), 2);
  EXPECT_EQ(c.feed(86), 1);
  EXPECT_NEAR(c.prediction(), 64.0 / 86.0, 1e-12);
}

TEST(PaperController, ClampsPAndLevels) {
  ControllerParams p;
  p.target_ms = 10;
  p.cooldown = 1;
  p.min_level = 2;
  p.max_level = 3;
  p.start_level = 1;   // clamped to min
  PaperController c(p);
  EXPECT_EQ(c.level(), 2);
  EXPECT_EQ(c.feed(100), 3);
  EXPECT_EQ(c.feed(99), 3);                    // p' = 0.99 -> 0.95; at max level: stays
  EXPECT_DOUBLE_EQ(c.prediction(), 0.95);
  EXPECT_EQ(c.feed(99), 3);
}

namespace {

// A frame-time model t(a) = load * (c + d x(a)) with multiplicative noise, and a run of one controller.
struct Trace {
  double c, d, target;
  double noise;        // +- relative, uniform
  int frames;
  int load_up = -1, load_down = -1;   // frames where the load doubles and where it falls back
  unsigned seed = 1;
};

struct Trial {
  std::vector<int> levels;     // level of each frame
  std::vector<double> times;
};

double share(int a) { return 1.0 / ((double)a * a); }

Trial run(LevelController& ctl, const Trace& tr) {
  std::mt19937 rng(tr.seed);
  std::uniform_real_distribution<double> u(-tr.noise, tr.noise);
  Trial r;
  for (int f = 0; f < tr.frames; ++f) {
    const double load = (tr.load_up >= 0 && f >= tr.load_up && (tr.load_down < 0 || f < tr.load_down)) ? 2.0 : 1.0;
    const int a = ctl.level();
    const double t = load * (tr.c + tr.d * share(a)) * (1.0 + u(rng));
    r.levels.push_back(a);
    r.times.push_back(t);
    ctl.feed(t);
  }
  return r;
}

// The frame from which the level stays constant until `end`.
int settle_frame(const Trial& r, int begin, int end) {
  int s = begin;
  for (int f = begin + 1; f < end; ++f)
    if (r.levels[f] != r.levels[f - 1]) s = f;
  return s - begin;
}

int changes(const Trial& r, int begin, int end) {
  int n = 0;
  for (int f = begin + 1; f < end; ++f) n += r.levels[f] != r.levels[f - 1];
  return n;
}

// The level whose noise-free time is nearest the target.
int best_level(const Trace& tr, double load, int max_level) {
  int best = 1;
  for (int a = 1; a <= max_level; ++a)
    if (std::fabs(load * (tr.c + tr.d * share(a)) - tr.target) < std::fabs(load * (tr.c + tr.d * share(best)) - tr.target))
      best = a;
  return best;
}

std::unique_ptr<LevelController> make(const char* name, const Trace& tr) {
  ControllerParams p;
  p.target_ms = tr.target;
  p.max_level = 16;
  return make_controller(name, p);
}

}  // namespace

TEST(Controllers, SettleStayAndFollowTheLoad) {
  // t(a) = 20 + 2000 / a^2 ms: level 5 gives 100 ms; doubled load, level 7 (2 * 60.8 = 121.6 ms).
  // Settle bounds stated here: the paper's controller within 80 frames (one level per change and a
  // cooldown of 10), the model controller within 25.
  for (const char* name : {"paper", "model"})
    for (double noise : {0.0, 0.1})
      for (unsigned seed : {1u, 2u, 3u}) {
        Trace tr{20, 2000, 100, noise, 900, 300, 600, seed};
        auto ctl = make(name, tr);
        Trial r = run(*ctl, tr);
        const std::string what = std::string(name) + " noise " + std::to_string(noise) + " seed " + std::to_string(seed);
        const int settle_bound = std::string(name) == "paper" ? 80 : 25;
        EXPECT_LE(settle_frame(r, 0, 300), settle_bound) << what;
        // Steady: at most one change per 100 frames once settled.
        EXPECT_LE(changes(r, settle_bound, 300), 2) << what;
        EXPECT_NEAR(r.levels[299], best_level(tr, 1.0, 16), 1) << what;
        // The load doubles at 300: a change up within 30 frames; it falls back at 600: down within 30.
        int up = -1, down = -1;
        for (int f = 300; f < 330; ++f) if (up < 0 && r.levels[f] > r.levels[299]) up = f;
        for (int f = 600; f < 630; ++f) if (down < 0 && r.levels[f] < r.levels[599]) down = f;
        EXPECT_GE(up, 0) << what;
        EXPECT_GE(down, 0) << what;
        EXPECT_LE(changes(r, 400, 600), 2) << what;
        EXPECT_NEAR(r.levels[599], best_level(tr, 2.0, 16), 1) << what;
        EXPECT_NEAR(r.levels[899], best_level(tr, 1.0, 16), 1) << what;
      }
}

TEST(Controllers, TheModelControllerWinsOnSettleTimeOnMostTraces) {
  // The same traces through both: settle time after the start and the mean distance to the target
  // over the whole run. The model controller must settle faster on most of them; the distance is
  // reported (and counted) too, so the trade-off is visible.
  std::vector<Trace> traces;
  unsigned seed = 10;
  for (double c : {5.0, 20.0, 60.0})
    for (double d : {500.0, 2000.0, 8000.0})
      for (double target : {50.0, 100.0, 250.0})
        if (c < target * 0.8) traces.push_back({c, d, target, 0.1, 300, -1, -1, seed++});
  int model_settles_faster = 0, model_closer = 0;
  for (const Trace& tr : traces) {
    auto paper = make("paper", tr), model = make("model", tr);
    Trial rp = run(*paper, tr), rm = run(*model, tr);
    const int sp = settle_frame(rp, 0, tr.frames), sm = settle_frame(rm, 0, tr.frames);
    double ep = 0, em = 0;
    for (int f = 0; f < tr.frames; ++f) {
      ep += std::fabs(rp.times[f] - tr.target);
      em += std::fabs(rm.times[f] - tr.target);
    }
    model_settles_faster += sm < sp;
    model_closer += em < ep;
    std::printf("c=%5.1f d=%6.0f target=%5.0f  settle paper %3d model %3d  mean |t - target| paper %7.2f model %7.2f\n",
                tr.c, tr.d, tr.target, sp, sm, ep / tr.frames, em / tr.frames);
  }
  std::printf("model settles faster on %d of %zu traces, is closer to the target on %d\n", model_settles_faster,
              traces.size(), model_closer);
  EXPECT_GT(model_settles_faster * 2, (int)traces.size());
  EXPECT_GT(model_closer * 2, (int)traces.size());
}

TEST(Controllers, BadParametersAreInputErrors) {
  ControllerParams p;
  EXPECT_THROW(make_controller("pid", p), InputError);
  p.min_level = 0;
  EXPECT_THROW(make_controller("paper", p), InputError);
  p.min_level = 4;
  p.max_level = 3;
  EXPECT_THROW(make_controller("model", p), InputError);
  p.max_level = 8;
  p.target_ms = NAN;
  EXPECT_THROW(make_controller("model", p), InputError);
}

TEST(Controllers, WhereAmortizingDoesNotPayTheModelControllerStaysAtTheLowestLevel) {
  // Tiny data: every level costs the same 20 ms (the per-image costs are all), the target is 5 ms.
  // The model controller tries higher levels, finds none faster, goes back to level 1 and stays, and
  // says so; a trace whose time does fall with the pixels amortizes as before. The first frame
  // (one-time costs, 10x here) does not count.
  for (double noise : {0.0, 0.05})
    for (unsigned seed : {1u, 2u}) {
      Trace flat{20, 0, 5, noise, 200, -1, -1, seed};
      ControllerParams p;
      p.target_ms = flat.target;
      p.max_level = 16;
      ModelController ctl(p);
      std::mt19937 rng(seed);
      std::uniform_real_distribution<double> u(-noise, noise);
      std::vector<int> levels;
      for (int f = 0; f < flat.frames; ++f) {
        levels.push_back(ctl.level());
        ctl.feed((f == 0 ? 10.0 : 1.0) * 20.0 * (1.0 + u(rng)));
      }
      const std::string what = "noise " + std::to_string(noise) + " seed " + std::to_string(seed);
      EXPECT_FALSE(ctl.amortization_pays()) << what;
      EXPECT_GT(*std::max_element(levels.begin(), levels.begin() + 50), 1) << what;   // it did try
      for (int f = 100; f < flat.frames; ++f) ASSERT_EQ(levels[f], 1) << what << " frame " << f;
      // Falling with the pixels (t(a) = 2 + 200 / a^2): amortizes, and says it pays.
      Trace steep{2, 200, 5, noise, 200, -1, -1, seed};
      ModelController ctl2(p);
      Trial r = run(ctl2, steep);
      EXPECT_TRUE(ctl2.amortization_pays()) << what;
      EXPECT_NEAR(r.levels.back(), best_level(steep, 1.0, 16), 1) << what;
    }
}

// Clustered data (paper Fig. 9): a lattice frame draws only the points its phase samples, so frame
// times repeat with the level's cycle (a^2 frames): here all of a level's work falls in one frame of
// each cycle (t = 2.5 ms, and 24.5 ms more once per cycle; the mean 2.5 + 24.5 / a^2, native 27 ms).
// At a target of 12.5 ms level 2 (mean 8.6 ms) is the level closest to it. The controller must find
// it and hold it: per-cycle means, not single frames, are a level's time.
TEST(Controllers, FrameTimesThatRepeatWithTheCycleDoNotMakeTheModelControllerOscillate) {
  ControllerParams p;
  p.target_ms = 12.5;
  p.max_level = 16;
  p.start_level = 1;
  ModelController c(p);
  int level = c.level(), changes = 0, at_two = 0;
  std::vector<int> phase(17, 0);
  std::string trace;
  for (int f = 0; f < 400; ++f) {
    const int cycle = level * level;
    const double t = 2.5 + (phase[level]++ % cycle == 0 ? 24.5 : 0.0);
    const int next = c.feed(t);
    if (f >= 100) {
      changes += next != level;
      at_two += level == 2;
    }
    if (f < 120) trace += std::to_string(level) + " ";
    level = next;
  }
  EXPECT_EQ(changes, 0) << trace;
  EXPECT_EQ(at_two, 300) << trace;
}
