#pragma once
// Adaptive amortization level: controllers fed with one frame time per frame, each answering the
// level of the next frame. Pure objects (no rendering, no clock), so that tests drive them with
// synthetic frame-time models and any logged run can be replayed.
//
// PaperController: Becher et al. §3.3 exactly (eqs. 7-12): the mean frame time over the look-back
//   window m' = min(frames since the last change, m), the prediction factor p, the leeway biased
//   towards the current level (lambda), one level per change, a cooldown of k frames after which p
//   is re-estimated from the averages before and after the change and clamped to [p_min, p_max].
// ModelController (the default): uses what is known about the renderer. A frame's time is modelled
//   as fixed + per-pixel part, t(a) = c + d * x(a), with x(a) = 1 / (ax * ay) the share of native
//   pixels a frame of level a renders (1/a^2 isotropic, 1/a horizontal or vertical). The shape c/d
//   is fitted by least squares over the mean frame times of the levels seen (older levels weigh less),
//   the scale comes from the current level's recent frames, so a load change is seen at once (and a
//   jump in the current level's frame times rescales the other levels' means). It jumps straight to
//   the level predicted closest to the target (a frame over it counting twice), when that is closer
//   by a margin. A level measured lately predicts itself; frame times that repeat with the level's
//   cycle (clustered data, paper Fig. 9) are averaged over whole cycles.
#include <memory>
#include <string>
#include <vector>

#include "amort/sampling.h"

namespace amortile {

struct ControllerParams {
  double target_ms = 100.0;   // 1000 / target fps
  int min_level = 1, max_level = 16;
  int start_level = 1;
  Mode mode = Mode::Isotropic;
  // The paper's (defaults as published; p_init is not given there: 0.5, halfway in the clamp).
  int window = 100;           // m
  int cooldown = 10;          // k
  double bias = 0.1;          // lambda
  double p_init = 0.5, p_min = 0.25, p_max = 0.95;
  // The model controller's.
  int settle = 1;             // frames at a new level that do not count (one-time costs: its buckets are sorted)
  int warmup = 1;             // the sequence's first frames that do not count (kernel builds, allocations)
  int recent = 8;             // frames of the current level whose mean sets the model's scale
  double margin = 0.1;        // a change must bring the prediction closer to the target by this share of it
  double forget = 0.97;       // weight per frame of age of another level's mean in the shape fit
  double shift = 0.3;         // a load change: the last 3 frames' mean off the earlier ones by this share
};

class LevelController {
 public:
  explicit LevelController(const ControllerParams& p) : p_(p), level_(clamp(p.start_level)) {}
  virtual ~LevelController() = default;
  int level() const { return level_; }
  const ControllerParams& params() const { return p_; }
  // The time of the frame just rendered at level(); returns the level of the next frame.
  virtual int feed(double frame_ms) = 0;
  // Whether amortizing pays (the model controller measures it; the paper's always assumes so).
  virtual bool amortization_pays() const { return true; }

 protected:
  int clamp(int a) const { return a < p_.min_level ? p_.min_level : (a > p_.max_level ? p_.max_level : a); }
  ControllerParams p_;
  int level_;
};

class PaperController : public LevelController {
 public:
  explicit PaperController(const ControllerParams& p) : LevelController(p), pred_(p.p_init) {}
  int feed(double frame_ms) override;
  double prediction() const { return pred_; }   // p
  double average() const { return avg_; }       // t_avg after the last feed

 private:
  std::vector<double> since_change_;   // frame times since the last change (the last m kept)
  int frames_since_change_ = 0;
  bool changed_ = false;               // a change happened whose p update is still due
  double pred_, avg_ = 0.0, avg_last_ = 0.0;
  int level_last_ = 0;
};

class ModelController : public LevelController {
 public:
  explicit ModelController(const ControllerParams& p);
  int feed(double frame_ms) override;
  double predict(int level) const;     // t(level) by the current model (0 before a first estimate)
  // False once a higher level was measured no faster than the lowest (the controller went back to
  // it and stays there while the model predicts no gain); true when it last chose a higher level.
  bool amortization_pays() const override { return pays_; }

 private:
  static constexpr int kCycleWindow = 16;   // cycles up to this many frames are averaged whole
  static constexpr long kMeasuredFrames = 300;   // a level measured this recently predicts itself
  struct LevelStat { double mean = 0.0; double weight = 0.0; long last_frame = -1; };
  double share(int a) const;           // x(a)
  std::vector<LevelStat> stats_;       // per level: mean of its settled frames, a recency weight
  std::vector<double> current_;        // settled frame times at the current level
  int frames_at_level_ = 0;
  long frame_ = 0;
  bool pays_ = true;
};

// "paper" or "model"; anything else is an InputError naming the option.
std::unique_ptr<LevelController> make_controller(const std::string& name, const ControllerParams& p);

}  // namespace amortile
