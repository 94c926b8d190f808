#include "api/summary.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "host/image_io.h"

namespace amortile {

RowCounts count_rows(const Table& table, PlotKind kind, const std::vector<int>& columns,
                     const std::vector<std::pair<double, double>>& ranges, int cat_column, std::size_t ncat,
                     const Scene* rest) {
  RowCounts n;
  n.read = table.rows;
  n.skipped = table.skipped_rows;
  n.per_category.assign(cat_column >= 0 ? ncat : 0, 0);
  const std::size_t d = columns.size();
  // Each column's window of float offsets, as the kernels test it (at_cell: v >= lo && v <= hi, false
  // for NaN): the floats whose origin + v lies in the range, from make_axis itself; or, for a column
  // that an axis of `rest` reads from a view column, that column and that axis's window (every axis
  // of one column keeps the same rows: view_column keeps a value inside exactly when its double is).
  std::vector<const float*> values(d);
  std::vector<float> lo(d), hi(d);
  for (std::size_t k = 0; k < d; ++k) {
    const Column& c = table.columns[(std::size_t)columns[k]];
    std::vector<float> edges;
    const AxisMap m = make_axis(ranges[k].first, ranges[k].second, 0, 1, false, 0, edges, c.origin);
    values[k] = c.data();
    lo[k] = m.lo;
    hi[k] = m.hi;
  }
  if (rest && rest->view_table) {
    // The map of column k: scatter maps k; SPLOM panel (i, j) holds maps 2p (column i) and 2p + 1 (j);
    // PCP axis k.
    std::vector<const AxisMap*> map_of(d, nullptr);
    if (rest->primitive == Scene::Primitive::Lines) {
      for (std::size_t k = 0; k < d && k < rest->axes.size(); ++k) map_of[k] = &rest->axes[k].y;
    } else if (kind == PlotKind::Scatter) {
      for (std::size_t k = 0; k < d && k < rest->maps.size(); ++k) map_of[k] = &rest->maps[k];
    } else {
      for (std::size_t i = 0, p = 0; i < d; ++i)
        for (std::size_t j = i + 1; j < d; ++j, ++p) {
          if (!map_of[i] && 2 * p < rest->maps.size()) map_of[i] = &rest->maps[2 * p];
          if (!map_of[j] && 2 * p + 1 < rest->maps.size()) map_of[j] = &rest->maps[2 * p + 1];
        }
    }
    for (std::size_t k = 0; k < d; ++k) {
      if (!map_of[k]) continue;
      const AxisMap& m = *map_of[k];
      if ((std::size_t)m.column < table.columns.size()) continue;
      values[k] = rest->view_table->columns[(std::size_t)m.column].data();
      lo[k] = m.lo;
      hi[k] = m.hi;
    }
  }
  const float* cat = cat_column >= 0 ? table.columns[(std::size_t)cat_column].data() : nullptr;
  auto in = [&](std::size_t k, std::size_t r) { return values[k][r] >= lo[k] && values[k][r] <= hi[k]; };
  for (std::size_t r = 0; r < table.rows; ++r) {
    bool all_ok = true;
    for (std::size_t k = 0; k < d; ++k) all_ok &= in(k, r);
    const float code = cat ? cat[r] : 0.0f;
    if (all_ok && code == code) {
      ++n.drawn;
      if (cat) ++n.per_category[(std::size_t)code];
      continue;
    }
    // The few rows not drawn in full: which.
    bool any_missing = code != code;   // no category draws a row without one
    for (std::size_t k = 0; k < d; ++k) any_missing |= values[k][r] != values[k][r];
    if (any_missing) ++n.missing;
    else ++n.out_of_range;
    if (code != code || kind == PlotKind::Scatter) continue;
    bool part = false;
    if (kind == PlotKind::Splom) {
      std::size_t present = 0;
      for (std::size_t k = 0; k < d; ++k) present += in(k, r);
      part = present >= 2;   // the panel of any two of them
    } else {
      for (std::size_t k = 0; k + 1 < d && !part; ++k) part = in(k, r) && in(k + 1, r);   // one segment
    }
    n.partly_drawn += part;
  }
  return n;
}

std::string hex_color(const Rgba& c) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c.r, c.g, c.b);
  return buf;
}

static const char* plot_name(PlotKind kind) {
  return kind == PlotKind::Scatter ? "scatter" : kind == PlotKind::Splom ? "splom" : "pcp";
}

RenderSummary summarize_render(const RenderJob& job, const PreparedJob& prepared, const DrawnLevel& level,
                               const RowCounts* rows) {
  const Table& table = *prepared.table;
  const SceneBuilder& scenes = *prepared.scenes;
  const PlotSpec& spec = scenes.spec();
  RenderSummary s;
  s.data = job.data;
  s.plot = plot_name(spec.kind);
  s.width = spec.width;
  s.height = spec.height;
  s.level = level;
  std::vector<int> cols;
  for (std::size_t k = 0; k < spec.columns.size(); ++k) {
    cols.push_back((int)table.column_index(spec.columns[k]));
    RenderSummary::Axis a;
    a.column = spec.columns[k];
    std::tie(a.lo, a.hi) = scenes.ranges()[k];
    const Column& column = table.columns[(std::size_t)cols.back()];
    a.time = column.time;
    if (spec.kind == PlotKind::Scatter) {
      a.axis.assign(1, k == 0 ? 'x' : 'y');
      a.given = (k == 0 ? spec.x_range : spec.y_range).has_value();
    } else {
      a.given = !spec.column_ranges.empty() || (spec.kind == PlotKind::Pcp && spec.y_range.has_value());
    }
    if (!a.given && !column.exact) {
      // A range from the data is an origin plus float32 offsets, which resolve 2^-24 of the largest
      // offset: 7 digits of it, and as many more as the values are larger than the offsets.
      const double mag = std::max(std::fabs(a.lo), std::fabs(a.hi));
      const double off = std::max(std::fabs(a.lo - column.origin), std::fabs(a.hi - column.origin));
      a.digits = 7 + (off > 0 && mag > off ? (int)std::ceil(std::log10(mag / off)) : 0);
      a.digits = std::min(a.digits, 17);
    }
    s.axes.push_back(a);
  }
  if (!rows) {
    const Scene rest = scenes.build({});   // its view columns, if any, come from the builder's cache
    s.rows = count_rows(table, spec.kind, cols, scenes.ranges(), prepared.cat_column, prepared.ncat, &rest);
  } else {
    s.rows = *rows;
  }
  if (prepared.cat_column >= 0) {
    s.color_by = job.color_by;
    const Column& c = table.columns[(std::size_t)prepared.cat_column];
    // The colours shade_categorical gets (api/session.cpp run_render).
    const std::vector<Rgba> colors = category_colors(prepared.ncat);
    for (std::size_t k = 0; k < prepared.ncat; ++k) s.categories.push_back({c.categories[k], colors[k], s.rows.per_category[k]});
  }
  return s;
}

static std::string number(double v, int digits = 10) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

nlohmann::json to_json(const RenderSummary& s) {
  using nlohmann::json;
  json j;
  j["data"] = s.data;
  j["plot"] = s.plot;
  j["rows"] = {{"read", s.rows.read},
               {"drawn", s.rows.drawn},
               {"missing", s.rows.missing},
               {"out_of_range", s.rows.out_of_range},
               {"partly_drawn", s.rows.partly_drawn},
               {"skipped_malformed", s.rows.skipped}};
  json axes = json::array();
  for (const auto& a : s.axes) {
    json e = {{"column", a.column}, {"min", a.lo}, {"max", a.hi}, {"given", a.given}, {"time", a.time}};
    if (!a.axis.empty()) e["axis"] = a.axis;
    if (a.time) {
      e["min_text"] = format_time(a.lo);
      e["max_text"] = format_time(a.hi);
    }
    axes.push_back(e);
  }
  j["axes"] = axes;
  j["width"] = s.width;
  j["height"] = s.height;
  json level = {{"amortized", s.level.amortized}};
  if (s.level.amortized) {
    level["level"] = s.level.level;
    level["auto"] = s.level.auto_level;
    level["mode"] = mode_name(s.level.mode);
    level["frames"] = s.level.frames;
    if (s.level.camera)
      level["camera"] = {{"zoom", s.level.camera->zoom}, {"offset_px", {s.level.camera->off_x, s.level.camera->off_y}}};
  }
  j["level"] = level;
  if (s.color_by.empty()) {
    j["color_by"] = nullptr;
  } else {
    json cats = json::array();
    for (const auto& c : s.categories) cats.push_back({{"name", c.name}, {"color", hex_color(c.color)}, {"rows", c.rows}});
    j["color_by"] = {{"column", s.color_by}, {"categories", cats}};
  }
  return j;
}

std::string summary_line(const RenderSummary& s) {
  const RowCounts& n = s.rows;
  std::string o = s.plot + " of " + s.data + ": " + std::to_string(n.read) + " rows read";
  if (n.skipped) o += " (" + std::to_string(n.skipped) + " malformed skipped)";
  o += ", " + std::to_string(n.drawn) + " drawn, " + std::to_string(n.missing) + " missing, " +
       std::to_string(n.out_of_range) + " out of range";
  if (s.plot != "scatter" && n.missing + n.out_of_range > 0) o += " (" + std::to_string(n.partly_drawn) + " of them drawn in part)";
  o += ";";
  for (std::size_t k = 0; k < s.axes.size(); ++k) {
    const auto& a = s.axes[k];
    auto text = [&](double v) { return a.time ? format_time(v) : number(v, a.digits); };
    o += (k ? ", " : " ") + (a.axis.empty() ? "" : a.axis + " ") + a.column + " " + text(a.lo) + ".." + text(a.hi);
  }
  o += "; " + std::to_string(s.width) + "x" + std::to_string(s.height) + ", ";
  if (!s.level.amortized) {
    o += "native";
  } else {
    o += "amortized " + std::string(s.level.auto_level ? "auto, last level " : "level ") + std::to_string(s.level.level) +
         " " + mode_name(s.level.mode) + ", " + std::to_string(s.level.frames) + " frames";
    if (s.level.camera)
      o += ", last camera zoom " + number(s.level.camera->zoom) + " offset " + number(s.level.camera->off_x) + "," +
           number(s.level.camera->off_y) + " px";
  }
  if (!s.color_by.empty()) {
    o += "; " + s.color_by + ":";
    for (std::size_t k = 0; k < s.categories.size(); ++k)
      o += (k ? ", " : " ") + s.categories[k].name + " " + hex_color(s.categories[k].color);
  }
  return o;
}

void report_summary(const RenderJob& job, const PreparedJob& prepared, const DrawnLevel& level, std::ostream& err,
                    const RowCounts* rows) {
  if (job.quiet && job.summary.empty()) return;
  const RenderSummary s = summarize_render(job, prepared, level, rows);
  if (!job.summary.empty()) write_file_atomic(job.summary, to_json(s).dump(2) + "\n");
  if (!job.quiet) err << "amortile: " << summary_line(s) << "\n";
}

}  // namespace amortile
