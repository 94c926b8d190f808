// amortile._core: the library's API for Python (nanobind). The Python package (amortile/__init__.py)
// speaks Datashader's vocabulary on top of it; scene building and validation are the library's
// (api/options.h validate_render, api/session.h), exactly as for the command line.
//
// nanobind rather than pybind11: its nb::ndarray takes NumPy arrays as views with dtype, shape and
// contiguity checked at the boundary (the zero-copy float32 columns need that) and returns arrays
// owned by C++ capsules; modules build and load faster and are smaller.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/map.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <atomic>
#include <cstring>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "amort/amortizer.h"
#include "api/options.h"
#include "api/session.h"
#include "api/view.h"
#include "host/cl_runtime.h"
#include "host/error.h"
#include "host/image_io.h"
#include "raster/shade.h"
#include "host/large_array.h"
#include "kernels/shared_types.h"
#include "raster/layout.h"
#include "raster/raster_pass.h"

namespace nb = nanobind;
using namespace amortile;

namespace {

using F32 = nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using F64 = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;

// One OpenCL context (device, compiled kernels) shared by every call that names its device; calls
// are serialised on it, with the GIL released.
struct Context {
  Session session;
  std::mutex mutex;
  bool closed = false;
  // The last table's block of packed columns (make_table), taken again by a table of the same size
  // once nothing else holds it: a fresh block pays a page fault per page (the copy into it takes
  // twice as long). Up to 512 MiB; read and replaced with the GIL held.
  std::shared_ptr<void> block;
  std::size_t block_bytes = 0;
  void check() const {
    if (closed) throw DeviceError("this device context is closed; create a new one (amortile.Canvas(..., device=...))");
  }
};

std::atomic<long> g_table_id{0};

// A Python-owned object kept alive by the table that views it (released with the GIL held).
std::shared_ptr<const void> keep_alive(nb::handle h) {
  auto* o = new nb::object(nb::borrow(h));
  return std::shared_ptr<const void>(o, [](const void* p) {
    nb::gil_scoped_acquire gil;
    delete static_cast<const nb::object*>(p);
  });
}

// The table of the given columns, packed (host/table.h pack_columns: a device that shares the
// host's memory reads it in place): float32 contiguous arrays are copied as they are, float64 arrays
// (any stride) become float32 offsets from an origin (no float64 copy), as the CSV reader keeps
// them, written straight into their place; `categories` names a column's codes (float codes
// 0..n-1, NaN for missing).
struct Doubles {
  const double* data;
  std::size_t n;
  std::ptrdiff_t stride;
};

using Origins = std::map<std::string, double>;

std::shared_ptr<Table> make_table(const nb::dict& columns, const std::map<std::string, std::vector<std::string>>& categories,
                                  std::map<std::size_t, Doubles>* doubles = nullptr, const Origins& origins = {},
                                  Context* reuse = nullptr) {
  auto t = std::make_shared<Table>();
  t->source = "<python>";
  struct Source {
    std::string name;
    nb::handle value;
    F32 f32;
    F64 f64;
    bool is32;
  };
  std::vector<Source> sources;
  for (auto [key, value] : columns) {
    Source s{nb::cast<std::string>(key), value, {}, {}, false};
    std::size_t n = 0;
    if (nb::try_cast(value, s.f32, false)) {
      s.is32 = true;
      n = s.f32.shape(0);
    } else if (nb::try_cast(value, s.f64, false)) {
      n = s.f64.shape(0);
    } else {
      throw InputError("column '" + s.name + "' must be a 1-D float32 (contiguous) or float64 array");
    }
    if (!sources.empty() && n != t->rows)
      throw InputError("column '" + s.name + "' has " + std::to_string(n) + " rows, the others " + std::to_string(t->rows));
    t->rows = n;
    sources.push_back(std::move(s));
  }
  if (sources.empty()) throw InputError("no columns to draw");
  const std::size_t rows = t->rows;
  const std::size_t bytes = rows * sources.size() * sizeof(float);
  std::shared_ptr<void> block;
  if (reuse && reuse->block && reuse->block.use_count() == 1 && reuse->block_bytes == bytes) block = reuse->block;
  else block = large_alloc(bytes);
  if (reuse) {
    reuse->block = bytes <= (std::size_t(512) << 20) ? block : nullptr;
    reuse->block_bytes = bytes;
  }
  float* base = static_cast<float*>(block.get());
  // Each column into its slot: a pass over its values (float64: the range, the origin and the
  // offsets), the columns on threads of their own where they are large (no Python inside).
  std::vector<Column> filled(sources.size());
  auto fill = [&](std::size_t k) {
    const Source& s = sources[k];
    Column& c = filled[k];
    c.name = s.name;
    float* dst = base + k * rows;
    if (s.is32) {   // copied as they are, and what set_values sees of float64 values (Column::seen)
      const ValueScan scan = scan_values(s.f32.data(), rows, dst);
      c.seen.lo = scan.lo;
      c.seen.hi = scan.hi;
      c.seen.infinite = scan.infinite;
      c.external = dst;
      c.external_rows = rows;
    } else {
      const auto o = origins.find(s.name);
      set_values(c, s.f64.data(), rows, s.f64.stride(0),
                 o == origins.end() ? std::numeric_limits<double>::quiet_NaN() : o->second, false, dst);
    }
  };
  const std::size_t threads = rows < (std::size_t(1) << 18) ? 1 : std::min<std::size_t>(sources.size(), std::max(1u, std::thread::hardware_concurrency()));
  if (threads <= 1) {
    for (std::size_t k = 0; k < sources.size(); ++k) fill(k);
  } else {
    nb::gil_scoped_release release;
    std::exception_ptr failed;
    std::mutex failed_mutex;
    auto work = [&](std::size_t w) {
      try {
        for (std::size_t k = w; k < sources.size(); k += threads) fill(k);
      } catch (...) {
        std::lock_guard<std::mutex> lock(failed_mutex);
        if (!failed) failed = std::current_exception();
      }
    };
    std::vector<std::thread> pool;
    std::size_t w = 1;   // worker 0's share on this thread, and any share whose thread did not start
    try {
      for (; w < threads; ++w) pool.emplace_back(work, w);
    } catch (const std::system_error&) {
      for (; w < threads; ++w) work(w);
    }
    work(0);
    for (auto& th : pool) th.join();
    if (failed) std::rethrow_exception(failed);
  }
  for (std::size_t k = 0; k < sources.size(); ++k) {
    Source& s = sources[k];
    Column c = std::move(filled[k]);
    if (!s.is32) {
      if (!c.exact) c.doubles = {s.f64.data(), rows, s.f64.stride(0), keep_alive(s.value)};   // the array's own, no copy
      if (doubles) (*doubles)[t->columns.size()] = {s.f64.data(), rows, s.f64.stride(0)};
    }
    c.keep = block;
    if (auto it = categories.find(c.name); it != categories.end()) {
      c.categories = it->second;
      if (c.categories.empty()) c.categories = {""};   // a category column without categories: all missing
    }
    t->columns.push_back(std::move(c));
  }
  return t;
}

template <class T>
nb::ndarray<nb::numpy, T> owned(std::vector<T>&& v, std::initializer_list<std::size_t> shape) {
  auto* heap = new std::vector<T>(std::move(v));
  nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  return nb::ndarray<nb::numpy, T>(heap->data(), shape, owner);
}

// An h x w image stored with rows bottom-up, as an array with row 0 = the top (a view of negative
// row stride): the Python's flip to y ascending (a[::-1]) is then the storage itself, no copy.
template <class T>
nb::object top_down_view(std::vector<T>&& v, std::size_t h, std::size_t w) {
  if (h == 0 || w == 0) return nb::cast(owned(std::move(v), {h, w}));
  auto* heap = new std::vector<T>(std::move(v));
  nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  const std::size_t shape[2] = {h, w};
  const std::int64_t strides[2] = {-(std::int64_t)w, 1};
  return nb::cast(nb::ndarray<nb::numpy, T>(heap->data() + (h - 1) * w, 2, shape, owner, strides));
}

OptionMap options_of(const std::map<std::string, std::string>& options, const std::string& data) {
  OptionMap o(options.begin(), options.end());
  o["data"] = data;
  o["quiet"] = "";
  return o;
}

// The ranges a job does not give, as Datashader takes them from the data (and as the module's
// Python did before): min..max of each drawn column's finite values in double, widened by 1 both
// ways when that is one value, (-1, 1) with none (an empty table too), an error for an infinite value: of the values as
// make_table read them (Column::seen, in the pass that stores them; a float64 column's offsets may
// round them).
void fill_data_ranges(PlotSpec& spec, const Table& t) {
  if (spec.kind == PlotKind::Pcp) return;   // the Python gives its one y range
  auto range_of = [&](const std::string& name) {
    const Column& c = t.columns.at(t.column_index(name));
    if (c.seen.infinite) throw InputError("column '" + c.name + "' holds infinite values; give an explicit range");
    if (!(c.seen.lo <= c.seen.hi)) return std::pair<double, double>{-1.0, 1.0};
    if (c.seen.lo == c.seen.hi) return std::pair<double, double>{c.seen.lo - 1.0, c.seen.hi + 1.0};
    return std::pair<double, double>{c.seen.lo, c.seen.hi};
  };
  if (spec.kind == PlotKind::Scatter && spec.columns.size() == 2) {
    if (!spec.x_range) spec.x_range = range_of(spec.columns[0]);
    if (!spec.y_range) spec.y_range = range_of(spec.columns[1]);
  } else if (spec.kind == PlotKind::Splom && spec.column_ranges.empty()) {
    for (const std::string& name : spec.columns) spec.column_ranges.push_back(range_of(name));
  }
}

// A job on a table of Python columns, prepared in `ctx` under a key of its own; forgotten when done.
struct PythonJob {
  Context& ctx;
  RenderJob job;
  std::shared_ptr<Table> table;
  std::string key;
  std::map<std::size_t, Doubles> doubles;   // the float64 source of a table column (valid during the call)
  PythonJob(Context& c, const std::map<std::string, std::string>& options, const nb::dict& columns,
            const std::map<std::string, std::vector<std::string>>& categories, const Origins& origins = {})
      : ctx(c) {
    c.check();
    const std::string data = "<python table " + std::to_string(++g_table_id) + ">";
    for (const auto& [name, value] : options)
      if (name == "data" || name == "out" || name == "aggregate" || name == "frame-out" || name == "log" ||
          name == "camera-path")
        throw InputError("option '" + name + "' is not for the Python module");
    job = validate_render(options_of(options, data), false);
    table = make_table(columns, categories, &doubles, origins, &c);
    fill_data_ranges(job.spec, *table);
    table->source = "the table";
    key = table_key(job);
  }
  ~PythonJob() {
    std::lock_guard<std::mutex> lock(ctx.mutex);
    ctx.session.forget(key);
  }
};

nb::dict ranges_of(const SceneBuilder& scenes) {
  nb::dict out;
  for (std::size_t k = 0; k < scenes.spec().columns.size(); ++k)
    out[nb::str(scenes.spec().columns[k].c_str())] = nb::make_tuple(scenes.ranges()[k].first, scenes.ranges()[k].second);
  return out;
}

// Counts as uint32 when every value is a whole count (1-pixel points, aliased lines, below 2^32),
// else coverage as float32.
nb::object counts(const std::vector<std::uint64_t>& raw, const std::vector<float>& coverage, int h, int w) {
  // One pass: the counts while every value is a whole count (stored rows bottom-up, returned as a
  // view with row 0 = the top: top_down_view), else the coverage (given, or formed from raw: the
  // same bits).
  const std::size_t H = (std::size_t)h, W = (std::size_t)w;
  std::vector<std::uint32_t> c(raw.size());
  std::uint64_t part = 0;   // any bit below one count or above 32 bits of counts
  for (std::size_t y = 0; y < H; ++y) {
    const std::uint64_t* in = raw.data() + y * W;
    std::uint32_t* out = c.data() + (H - 1 - y) * W;
    for (std::size_t x = 0; x < W; ++x) {
      part |= in[x] & ((AT_WEIGHT_ONE - 1) | ~(std::uint64_t(0xffffffffu) * AT_WEIGHT_ONE));
      out[x] = (std::uint32_t)(in[x] / AT_WEIGHT_ONE);
    }
  }
  if (part == 0) return top_down_view(std::move(c), H, W);
  std::vector<float> cov = coverage.size() == raw.size() ? coverage : to_coverage(raw);
  return nb::cast(owned(std::move(cov), {(std::size_t)h, (std::size_t)w}));
}

// float64 columns drawn on one axis: offsets that keep Datashader's cell of every double value on
// that axis (layout.h snap_to_axis), so that a native render is exact for any float64 data.
void snap_float64(PythonJob& pj, const PreparedJob& p) {
  if (pj.doubles.empty()) return;
  const Scene scene = p.scenes->build({});
  std::vector<const AxisMap*> maps;
  for (const AxisMap& m : scene.maps) maps.push_back(&m);
  for (const PcpAxis& a : scene.axes) maps.push_back(&a.y);
  std::map<int, int> uses;
  for (const AxisMap* m : maps) ++uses[m->column];
  const PlotSpec& spec = p.scenes->spec();
  std::set<int> done;
  for (const AxisMap* m : maps) {
    auto d = pj.doubles.find((std::size_t)m->column);
    if (d == pj.doubles.end() || !done.insert(m->column).second) continue;
    if (pj.table->columns[(std::size_t)m->column].exact) continue;   // its offsets are its values already
    for (std::size_t k = 0; k < spec.columns.size(); ++k)
      if (pj.table->column_index(spec.columns[k]) == (std::size_t)m->column) {
        const auto [lo, hi] = p.scenes->ranges()[k];
        Column& col = pj.table->columns[(std::size_t)m->column];
        // make_table's packed block is this call's own: the column is snapped in its slot, packed still.
        // On several axes (a SPLOM's, of two sizes), its ends only: no value of [lo, hi] is lost.
        if (uses[m->column] == 1)
          snap_to_axis(col, d->second.data, d->second.n, d->second.stride, lo, hi, m->ncells,
                       const_cast<float*>(col.external));
        else
          clamp_to_range(col, d->second.data, d->second.n, d->second.stride, lo, hi, const_cast<float*>(col.external));
        break;
      }
  }
}

// The categories of a colour-by render as one (height, width, categories) array, rows bottom-up
// (Datashader's y ascending): uint32 counts while every value is a whole count, else float32
// coverage (the counts so far converted: exact). Each category is kept compact as it is rendered
// and the stack is interleaved once at the end, a block of pixels at a time (a category written
// straight into its interleaved place touches every cache line of the stack, once per category).
struct CategoryStack {
  std::size_t h, w, K;
  std::vector<std::vector<std::uint32_t>> counts;
  std::vector<std::vector<float>> coverage;   // once a value is not a whole count
  CategoryStack(std::size_t h, std::size_t w, std::size_t K) : h(h), w(w), K(K) {}
  void add(std::size_t, const std::uint64_t* acc) {
    const std::size_t n = h * w;
    if (coverage.empty()) {
      std::vector<std::uint32_t> c(n);
      bool whole = true;
      for (std::size_t i = 0; i < n; ++i) {
        whole &= acc[i] % AT_WEIGHT_ONE == 0 && acc[i] / AT_WEIGHT_ONE <= 0xffffffffu;
        c[i] = (std::uint32_t)(acc[i] / AT_WEIGHT_ONE);
      }
      if (whole) {
        counts.push_back(std::move(c));
        return;
      }
      for (auto& k : counts) {
        coverage.emplace_back(k.begin(), k.end());
        std::vector<std::uint32_t>().swap(k);
      }
      counts.clear();
    }
    coverage.emplace_back(n);
    to_coverage(acc, n, coverage.back().data());
  }
  template <class T>
  nb::object interleaved(std::vector<std::vector<T>>& parts) {
    std::vector<T> out(h * w * K);
    constexpr std::size_t block = 512;
    for (std::size_t y = 0; y < h; ++y)
      for (std::size_t x0 = 0; x0 < w; x0 += block) {
        const std::size_t x1 = std::min(w, x0 + block);
        T* o = out.data() + ((h - 1 - y) * w + x0) * K;
        for (std::size_t k = 0; k < K; ++k) {
          const T* in = parts[k].data() + y * w;
          for (std::size_t x = x0; x < x1; ++x) o[(x - x0) * K + k] = in[x];
        }
      }
    parts.clear();
    return nb::cast(owned(std::move(out), {h, w, K}));
  }
  nb::object array() { return coverage.empty() ? interleaved(counts) : interleaved(coverage); }
};

// Renders a job natively: (total, [per category], ranges, warnings); arrays with row 0 = the top
// (a 1-pixel scatter's counts as a view of negative row stride: top_down_view). Ranges the options
// do not give come from the data (fill_data_ranges). raw: the fixed-point integers themselves (uint64, AT_WEIGHT_ONE = one point), for sums of shards
// that must stay exact; origins: the float64 columns' origins (shards of one column take the whole's).
// stacked (not raw): the categories as one (height, width, categories) array, rows bottom-up
// (CategoryStack), in place of the list; the total None where the one pass over the rows gave them.
nb::tuple aggregate(Context& ctx, const std::map<std::string, std::string>& options, const nb::dict& columns,
                    const std::map<std::string, std::vector<std::string>>& categories, const Origins& origins,
                    bool raw, bool stacked) {
  PythonJob pj(ctx, options, columns, categories, origins);
  Aggregate agg;
  std::unique_ptr<SceneBuilder> scenes;
  std::unique_ptr<CategoryStack> stack;
  std::vector<std::string> warnings;
  {
    nb::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(ctx.mutex);
    ctx.check();
    ctx.session.tables[pj.key] = pj.table;
    std::ostringstream err;
    ProgressLine quiet{false, err, {}};
    PreparedJob p = prepare_render(pj.job, ctx.session, quiet, err);
    snap_float64(pj, p);
    if (stacked && !raw && render_category_counts(pj.job, ctx.session, p, quiet, agg, true, false)) {
      // One pass: the counts with rows bottom-up already (and no total: the caller stacks only).
    } else if (stacked && !raw && p.cat_column >= 0) {
      stack = std::make_unique<CategoryStack>(pj.job.spec.height, pj.job.spec.width, p.ncat);
      agg = render_aggregate(pj.job, ctx.session, p, quiet,
                             [&](std::size_t k, const std::uint64_t* acc) { stack->add(k, acc); });
    } else {
      // counts() forms any coverage itself; the counts of a frame drawn as counts as they are.
      agg = render_aggregate(pj.job, ctx.session, p, quiet, {}, false, !raw, true);
    }
    warnings = p.scenes->warnings();
    scenes = std::move(p.scenes);
  }
  const std::size_t h = (std::size_t)agg.height, w = (std::size_t)agg.width;
  const bool no_total = agg.total_raw.empty() && agg.total_counts.empty() && !agg.category_counts.empty();
  nb::object per;
  if (stack) {
    per = stack->array();
  } else if (!agg.category_counts.empty()) {
    const std::size_t K = agg.category_counts.size / (h * w);
    auto keep = std::make_unique<std::shared_ptr<void>>(std::move(agg.category_counts.memory));
    nb::capsule owner(keep.get(), [](void* p) noexcept { delete static_cast<std::shared_ptr<void>*>(p); });
    keep.release();   // the capsule owns it now
    per = nb::cast(nb::ndarray<nb::numpy, std::uint32_t>(agg.category_counts.data, {h, w, K}, owner));
  } else {
    nb::list list;
    for (std::size_t k = 0; k < agg.per_category.size(); ++k)
      list.append(raw ? nb::cast(owned(std::move(agg.per_category_raw[k]), {h, w}))
                      : counts(agg.per_category_raw[k], agg.per_category[k], agg.height, agg.width));
    per = list;
  }
  nb::object total = no_total ? nb::none()
                    : !agg.total_counts.empty() ? top_down_view(std::move(agg.total_counts), h, w)
                    : raw ? nb::cast(owned(std::move(agg.total_raw), {h, w}))
                          : counts(agg.total_raw, agg.total, agg.height, agg.width);
  return nb::make_tuple(total, per, ranges_of(*scenes), warnings);
}

// An amortized view (api/view.h) of Python columns.
struct PyView {
  std::unique_ptr<PythonJob> job;
  std::unique_ptr<View> view;
  PyView(Context& ctx, const std::map<std::string, std::string>& options, const nb::dict& columns,
         const std::map<std::string, std::vector<std::string>>& categories, int width, int height)
      : job(std::make_unique<PythonJob>(ctx, options, columns, categories)) {
    nb::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(ctx.mutex);
    ctx.session.tables[job->key] = job->table;
    std::ostringstream err;
    ProgressLine quiet{false, err, {}};
    const PreparedJob p = prepare_render(job->job, ctx.session, quiet, err);   // checks columns and ranges as a render does
    snap_float64(*job, p);   // the native camera's cells of float64 values: the aggregate's
    view = std::make_unique<View>(ctx.session, job->job, job->table, width, height);
    view->set_shade_frames(false);   // render() returns the accumulation only
  }
  ~PyView() {
    if (!view) return;
    nb::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(job->ctx.mutex);
    view.reset();
  }
  template <class F>
  auto locked(F f) {
    nb::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(job->ctx.mutex);
    job->ctx.check();
    return f();
  }
};

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "Amortile's library for Python (use the amortile package)";
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const DeviceError& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    } catch (const cl::Error& e) {
      PyErr_SetString(PyExc_RuntimeError, (std::string(e.what()) + " failed with " + cl_error_name(e.err())).c_str());
    }
  });

  m.def("devices", [] {
    std::vector<std::string> out;
    for (auto& d : list_devices()) out.push_back(std::to_string(d.index) + ": " + d.label() + " (" + d.type + ", " + d.version + ")");
    return out;
  });
  m.attr("weight_one") = (std::uint64_t)AT_WEIGHT_ONE;
  m.def("choose_origin", &choose_origin, "the origin a column of values in [lo, hi] that are not all float32 gets");
  // Raw fixed-point sums -> what aggregate() returns: uint32 counts when whole, else float32 coverage.
  m.def("from_raw", [](nb::ndarray<const std::uint64_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> a) {
    const std::size_t h = a.shape(0), w = a.shape(1);
    std::vector<std::uint64_t> raw(a.data(), a.data() + h * w);
    std::vector<float> cov(raw.size());
    to_coverage(raw.data(), raw.size(), cov.data());
    return counts(raw, cov, (int)h, (int)w);
  });

  using F32Image = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
  using F32Stack = nb::ndarray<const float, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
  auto shade_options = [](const std::string& how, const std::string& cmap, const std::string& background) {
    ShadeOptions o;
    o.how = parse_how(how);
    o.cmap = cmap;
    colormap(cmap);   // an unknown name fails here, naming the choices
    o.background = parse_color(background);
    return o;
  };
  m.def("shade", [shade_options](F32Image v, const std::string& how, const std::string& cmap, const std::string& bg) {
    const ShadeOptions o = shade_options(how, cmap, bg);
    const std::size_t h = v.shape(0), w = v.shape(1);
    std::vector<float> values(v.data(), v.data() + h * w);
    RgbaImage img;
    {
      nb::gil_scoped_release release;
      img = shade(values, (int)w, (int)h, o);
    }
    return owned(std::move(img.pixels), {h, w, 4});
  }, nb::arg("values"), nb::arg("how"), nb::arg("cmap"), nb::arg("background"));
  m.def("shade_categorical", [shade_options](F32Stack v, const std::string& how, const std::string& bg) {
    const ShadeOptions o = shade_options(how, "fire", bg);
    const std::size_t k = v.shape(0), h = v.shape(1), w = v.shape(2);
    if (k > 64) throw InputError(std::to_string(k) + " categories: at most 64 can be told apart by colour");
    std::vector<std::vector<float>> per(k);
    for (std::size_t c = 0; c < k; ++c) per[c].assign(v.data() + c * h * w, v.data() + (c + 1) * h * w);
    RgbaImage img;
    {
      nb::gil_scoped_release release;
      img = shade_categorical(per, (int)w, (int)h, category_colors(k), o);
    }
    return owned(std::move(img.pixels), {h, w, 4});
  }, nb::arg("per_category"), nb::arg("how"), nb::arg("background"));
  m.def("encode_png", [](nb::ndarray<const std::uint8_t, nb::ndim<3>, nb::c_contig, nb::device::cpu> rgba) {
    if (rgba.shape(2) != 4) throw InputError("encode_png needs an (H, W, 4) RGBA array");
    RgbaImage img;
    img.height = (int)rgba.shape(0);
    img.width = (int)rgba.shape(1);
    img.pixels.assign(rgba.data(), rgba.data() + rgba.size());
    const std::vector<std::uint8_t> png = encode_png(img);
    return nb::bytes(reinterpret_cast<const char*>(png.data()), png.size());
  });

  nb::class_<Context>(m, "Context")
      .def("__init__", [](Context* c, const std::string& device) {
        new (c) Context();
        c->session.device_selector = device;
        nb::gil_scoped_release release;
        c->session.rt();   // opens the device now: a bad selector fails here
      }, nb::arg("device") = "")
      .def_prop_ro("device", [](Context& c) {
        c.check();
        return c.session.rt().device_label();
      })
      .def("close", [](Context& c) {
        nb::gil_scoped_release release;
        std::lock_guard<std::mutex> lock(c.mutex);
        c.session = Session{};
        c.closed = true;
      })
      .def_prop_ro("closed", [](Context& c) { return c.closed; })
      .def("aggregate", &aggregate, nb::arg("options"), nb::arg("columns"), nb::arg("categories"),
           nb::arg("origins") = Origins{}, nb::arg("raw") = false, nb::arg("stacked") = false);

  nb::class_<PyView>(m, "View")
      .def(nb::init<Context&, const std::map<std::string, std::string>&, const nb::dict&,
                    const std::map<std::string, std::vector<std::string>>&, int, int>(),
           nb::arg("context"), nb::arg("options"), nb::arg("columns"), nb::arg("categories"), nb::arg("width"),
           nb::arg("height"), nb::keep_alive<1, 2>())
      .def("pan", [](PyView& v, double dx, double dy) { v.locked([&] { v.view->pan(dx, dy); return 0; }); })
      .def("zoom", [](PyView& v, double f, double x, double y) {
        v.locked([&] { v.view->zoom_about(f, x, y); return 0; });
      })
      .def("set_camera", [](PyView& v, double zoom, double ox, double oy) {
        v.locked([&] { v.view->set_camera(Camera{zoom, ox, oy}); return 0; });
      })
      .def_prop_ro("camera", [](PyView& v) {
        const Camera& c = v.view->camera();
        return nb::make_tuple(c.zoom, c.off_x, c.off_y);
      })
      .def("set_level", [](PyView& v, int level, const std::string& mode, double fps) {
        v.locked([&] { v.view->set_level(level, parse_mode(mode), fps); return 0; });
      })
      .def("refresh", [](PyView& v) { v.locked([&] { v.view->refresh(); return 0; }); })
      .def_prop_ro("level", [](PyView& v) { return v.view->level(); })
      .def_prop_ro("automatic", [](PyView& v) { return v.view->automatic(); })
      .def_prop_ro("mode", [](PyView& v) { return std::string(mode_name(v.view->mode())); })
      .def_prop_ro("target_fps", [](PyView& v) { return v.view->target_fps(); })
      .def("ranges", [](PyView& v) { return ranges_of(v.view->scenes()); })
      .def("render", [](PyView& v) {
        ViewFrame f = v.locked([&] { return v.view->render(); });
        std::vector<float> cov = v.view->coverage();
        nb::dict info;
        info["frame"] = f.info.frame;
        info["level"] = f.info.level;
        info["mode"] = std::string(mode_name(f.info.mode));
        info["phase"] = nb::make_tuple(f.info.phase_x, f.info.phase_y);
        info["render_ms"] = f.info.render_ms;
        info["reconstruct_ms"] = f.info.reconstruct_ms;
        info["total_ms"] = f.info.total_ms;
        info["converged"] = f.converged;
        info["camera"] = nb::make_tuple(f.camera.zoom, f.camera.off_x, f.camera.off_y);
        const int w = v.view->width(), h = v.view->height();
        nb::list parts;   // per category (count_cat), in code order
        for (const std::vector<float>& p : v.view->category_coverage())
          parts.append(owned(std::vector<float>(p), {(std::size_t)h, (std::size_t)w}));
        return nb::make_tuple(owned(std::move(cov), {(std::size_t)h, (std::size_t)w}), info, parts);
      });
}
