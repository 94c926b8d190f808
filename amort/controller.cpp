#include "amort/controller.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "host/error.h"

namespace amortile {

namespace {

double mean_of(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / (double)v.size();
}

}  // namespace

int PaperController::feed(double t) {
  since_change_.push_back(t);
  if ((int)since_change_.size() > p_.window) since_change_.erase(since_change_.begin());
  ++frames_since_change_;
  avg_ = mean_of(since_change_);   // over m' = min(frames since the last change, m)
  if (changed_) {
    if (frames_since_change_ < p_.cooldown) return level_;
    // End of the cooldown: eqs. 11-12.
    const double pp = level_ > level_last_ ? avg_ / avg_last_ : avg_last_ / avg_;
    pred_ = std::max(p_.p_min, std::min(pp, p_.p_max));
    changed_ = false;
  }
  const double tgt = p_.target_ms;
  const double texp = avg_ > tgt ? avg_ * pred_ : avg_ / pred_;   // eq. 8
  double tt = tgt;                                                   // eq. 9
  if (avg_ > tgt && texp < tgt) tt = tgt + p_.bias * (avg_ - texp);
  else if (avg_ < tgt && texp > tgt) tt = tgt - p_.bias * (avg_ - texp);
  int next = level_;                                                 // eq. 10
  const bool closer = std::fabs(texp - tt) < std::fabs(avg_ - tt);
  if (avg_ > tgt && closer) next = level_ + 1;
  else if (avg_ < tgt && closer) next = level_ - 1;
  next = clamp(next);
  if (next != level_) {
    avg_last_ = avg_;
    level_last_ = level_;
    level_ = next;
    since_change_.clear();
    frames_since_change_ = 0;
    changed_ = true;
  }
  return level_;
}

ModelController::ModelController(const ControllerParams& p) : LevelController(p), stats_(p.max_level + 1) {}

double ModelController::share(int a) const {
  return p_.mode == Mode::Isotropic ? 1.0 / ((double)a * a) : 1.0 / (double)a;
}

double ModelController::predict(int level) const {
  if (current_.empty()) return 0.0;
  // A level measured lately is its own measure (rescaled by load changes since): the model is for
  // levels not seen, and a fit through few levels can be far off a level it has seen (amortized
  // frames cost less than their share of pixels says, and a pure per-pixel fallback would predict
  // the native level from the current one at a fraction of what it measured).
  const LevelStat& seen = stats_[level];
  if (level != level_ && seen.weight > 0 && frame_ - seen.last_frame <= kMeasuredFrames) return seen.mean;
  // Shape: weighted least squares of mean = c + d x over the levels seen.
  double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  int levels = 0;
  for (int a = p_.min_level; a <= p_.max_level; ++a) {
    const LevelStat& s = stats_[a];
    if (s.weight <= 0) continue;
    const double w = s.weight * std::pow(p_.forget, (double)(frame_ - s.last_frame));
    const double x = share(a);
    sw += w; sx += w * x; sy += w * s.mean; sxx += w * x * x; sxy += w * x * s.mean;
    ++levels;
  }
  // One level seen, or a fit without meaning (noise, a load change half seen): all of the time per
  // pixel, c = 0. But once a level was measured no faster than the lowest (tiny data: the per-image
  // costs are all), a fit whose time does not fall with fewer pixels is taken as it is: flat, d = 0,
  // so that no level is predicted faster.
  double c = 0.0, d = 1.0;
  const double det = sw * sxx - sx * sx;
  if (levels >= 2 && det > 1e-12 * sw * sxx) {
    d = (sw * sxy - sx * sy) / det;
    c = (sy - d * sx) / sw;
    if (d <= 0.0 && !pays_) {
      c = sy / sw;
      d = 0.0;
    } else if (d <= 0.0 || c < 0.0) {
      c = 0.0;
      d = 1.0;
    }
  }
  // Scale: the current level's recent frames.
  const double scale = mean_of(current_) / (c + d * share(level_));
  return scale * (c + d * share(level));
}

int ModelController::feed(double t) {
  ++frame_;
  if (frame_ <= p_.warmup) return level_;                // one-time costs (kernel builds, first allocations)
  if (++frames_at_level_ <= p_.settle) return level_;   // a new level's first frames do not count
  // Frame times may repeat with the level's cycle (clustered data, paper Fig. 9: a phase draws only
  // the points it samples, so most of a cycle's work can fall in one of its frames). For cycles of up
  // to kCycleWindow frames the level's time is the mean of whole cycles: the window is a multiple of
  // the cycle, decisions wait for it to fill (but for frames all far too slow), and a load change
  // compares the last cycle with the one before. Longer cycles keep the plain window of `recent`.
  const LevelShape shape = level_shape(level_, p_.mode);
  const int cycle = shape.ax * shape.ay;
  const bool periodic = cycle > 1 && cycle <= kCycleWindow;
  const int window = periodic ? cycle * ((std::max(p_.recent, 1) + cycle - 1) / cycle) : p_.recent;
  const int tail_n = periodic ? cycle : 3;
  current_.push_back(t);
  if ((int)current_.size() > window) current_.erase(current_.begin());
  // A load change: the last frames (a cycle, or 3) off the earlier ones by more than the noise can
  // explain. The current mean restarts from them, and the other levels' means scale by the same
  // ratio (a load change scales fixed and per-pixel parts alike; the shape stays).
  if ((int)current_.size() >= 2 * tail_n) {
    const std::vector<double> head(current_.begin(), current_.end() - tail_n), tail(current_.end() - tail_n, current_.end());
    const double ratio = mean_of(tail) / mean_of(head);
    if (ratio > 1.0 + p_.shift || ratio < 1.0 / (1.0 + p_.shift)) {
      for (int a = p_.min_level; a <= p_.max_level; ++a)
        if (a != level_) stats_[a].mean *= ratio;
      current_ = tail;
    }
  }
  LevelStat& s = stats_[level_];
  s.mean = mean_of(current_);
  s.weight = (double)current_.size();
  s.last_frame = frame_;
  const double tgt = p_.target_ms, now = mean_of(current_);
  // Amortizing does not pay when a level's frames take about as long as the lowest level's (which
  // renders every pixel, exactly): back to the lowest level, and say so (amortization_pays()).
  const LevelStat& low = stats_[p_.min_level];
  const int whole = periodic ? cycle : std::min(3, p_.recent);   // frames that tell a level's time
  if (level_ != p_.min_level && low.weight > 0 && (int)current_.size() >= whole &&
      now >= (1.0 - p_.margin) * low.mean) {
    pays_ = false;
    level_ = p_.min_level;
    current_.clear();
    frames_at_level_ = 0;
    return level_;
  }
  // Decide on few frames only when far off the target (a miss by half is plain in one frame); within
  // a periodic window only when at least 3 frames, every one so far, take over 1.5 times the target
  // (fast frames there prove nothing: the cycle's slow frame may be still to come).
  if ((int)current_.size() < whole) {
    bool far = true;
    for (double x : current_) far &= periodic ? x > 1.5 * tgt : std::fabs(x - tgt) >= 0.5 * tgt && (x > tgt) == (now > tgt);
    if (!far || (periodic && (int)current_.size() < std::min(3, cycle))) return level_;
  }
  int best = level_;
  // A frame over the target misses the frame rate; one under it costs only sharpness for a cycle:
  // being over counts twice (so a level 7 ms over does not stay where one 7.5 ms under meets it).
  auto miss = [&](double t_ms) { return t_ms > tgt ? 2.0 * (t_ms - tgt) : tgt - t_ms; };
  double best_err = miss(now);
  for (int a = p_.min_level; a <= p_.max_level; ++a) {
    if (a == level_) continue;
    const double err = miss(predict(a));
    if (err < best_err - 1e-12 || (std::fabs(err - best_err) <= 1e-12 && std::abs(a - level_) < std::abs(best - level_))) {
      best = a;
      best_err = err;
    }
  }
  // A higher level must also be predicted faster than the lowest level by the margin.
  if (best > p_.min_level && low.weight > 0 && predict(best) >= (1.0 - p_.margin) * low.mean) best = level_;
  if (best != level_ && miss(now) - best_err > p_.margin * tgt) {
    if (best > p_.min_level) pays_ = true;
    level_ = best;
    current_.clear();
    frames_at_level_ = 0;
  }
  return level_;
}

std::unique_ptr<LevelController> make_controller(const std::string& name, const ControllerParams& p) {
  if (p.min_level < 1 || p.max_level < p.min_level)
    throw InputError("--min-level " + std::to_string(p.min_level) + " and --max-level " + std::to_string(p.max_level) +
                     " must satisfy 1 <= min <= max");
  if (!(p.target_ms > 0.0) || !std::isfinite(p.target_ms))
    throw InputError("--target-fps must be a positive number");
  if (name == "paper") return std::make_unique<PaperController>(p);
  if (name == "model") return std::make_unique<ModelController>(p);
  throw InputError("--controller '" + name + "' is not one of: model, paper");
}

}  // namespace amortile
