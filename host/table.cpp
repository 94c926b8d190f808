// Loading tables: CSV (plain or gzip-compressed) and NPY, read in double, kept as float32 offsets
// from a per-column origin (host/table.h).
//
// CSV dialect (RFC 4180 plus what real exports do):
//   * The first record is the header; a UTF-8 byte order mark before it is dropped.
//   * Records end in LF, CRLF or a lone CR. Lines that are empty or hold only spaces and tabs are
//     skipped anywhere in the file (so a trailing newline or a blank last line never makes a row).
//   * A field may be quoted with "..."; inside, "" is one quote, and commas and newlines are data.
//     Spaces and tabs around a field are dropped unless they are inside the quotes.
//   * Missing values (NaN) are the empty field and the spellings pandas' read_csv reads as NaN by
//     default, case-sensitively: #N/A, #N/A N/A, #NA, -1.#IND, -1.#QNAN, -NaN, -nan, 1.#IND, 1.#QNAN,
//     <NA>, N/A, NA, NULL, NaN, None, n/a, nan, null; and the texts of LoadOptions::na_values
//     (--na-values), matched before a field is read as a number (so "-999" can be one). A field
//     is compared whole, once its quotes and the blanks around it are dropped. They are missing in
//     every column: in a string column too, where they are no category.
//   * A column is numeric when every non-missing field parses completely as a number (std::from_chars
//     in double, plus an optional leading '+'; "nan", "inf", "-inf", "infinity" in any case are
//     accepted, "nan" in any case being missing, though "NAN" in a string column is text). It is a
//     time column (Column::time) when every non-missing field is an ISO 8601 date or date-time
//     (parse_time in host/table.h: 2024-03-01, 2024-03-01T12:30:00, 2024-03-01 12:30:00.25Z,
//     2024-03-01T12:30+02:00; no offset is UTC): seconds since the Unix epoch, stored as numbers
//     are. Otherwise (some other text, a date that is none such as 2024-02-30, numbers mixed with
//     dates) it is a string column: its values become codes into the sorted list of its distinct
//     non-missing strings.
//   * A string column whose fields are numbers (or dates) but for a few: at most 10 fields, or at
//     most 1% of its non-missing fields, and fewer than the numbers, stays a string column (nothing
//     is dropped) with a warning in Table::warnings that names the file, the column, how many fields
//     are not numbers, the first of them and its line, and suggests --na-values for them.
//     (--bad-rows skip does not drop such rows: it skips malformed rows only.)
//   * Text is UTF-8. A field or header name with invalid UTF-8, or with a control byte other than
//     tab, CR and LF (NUL, for one: a binary file read as CSV), is a bad row: an error naming file,
//     line and column, or skipped with --bad-rows skip (a bad header is always an error).
//   * A numeric value beyond float32's range is an error (naming file, line and column); one too
//     small to be represented becomes a signed zero.
// Line numbers in messages are 1-based, the header being line 1, and name the line where the
// record starts.
//
// Column types are guessed as the rows are read: every column starts numeric, becomes a time column
// at its first date (numbers are tried first, dates only on fields that are not numbers), and turns
// into a string column at the first field that is neither missing nor of its kind. If it had
// already stored values, the file is parsed once more with the now-known types (at most twice in
// all: the first pass has checked every field of every column that stays numeric or time).
#include "host/table.h"

#include "host/error.h"
#include "host/large_array.h"
#include "host/parse.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstdlib>
#include <bit>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <deque>
#include <functional>
#include <limits>
#include <new>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <unordered_set>

namespace amortile {

std::size_t Table::column_index(const std::string& name) const {
  for (std::size_t i = 0; i < columns.size(); ++i)
    if (columns[i].name == name) return i;
  std::string have;
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (i) have += ", ";
    have += columns[i].name;
  }
  if (columns.empty()) have = "(no columns)";
  std::vector<std::string> names;
  for (const Column& c : columns) names.push_back(c.name);
  throw InputError("unknown column '" + name + "' in " + source + did_you_mean(name, names) + "; it has: " + have);
}

double choose_origin(double lo, double hi) {
  const double spread = hi - lo;
  const double mag = std::max(std::fabs(lo), std::fabs(hi));
  if (!(mag > 4 * spread)) return 0.0;
  if (spread == 0) return lo;   // a constant column: every offset 0
  int e;
  std::frexp(spread, &e);   // 2^(e-1) <= spread < 2^e
  const double q = std::ldexp(1.0, e - 3);
  if (q == 0) return lo;
  // |x - origin| <= spread and |x| > 4 spread, so x and origin are within a factor 2 of each other:
  // x - origin is exact (Sterbenz).
  return std::round((lo + 0.5 * spread) / q) * q;
}

namespace {
// scan_values' loop: the min and max of the values that are not NaN (an infinity among them shows
// there; the finite ones are then found again), branch-free with the order of the min, max and or
// free, so that it vectorizes. Cloned for AVX2 on x86-64, where the baseline build vectorizes no
// double-to-float conversion (flights-3m's 3M doubles: 2.7 against 1.0 ms, AMD EPYC VM).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define AT_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define AT_CLONES
#endif
template <class T>
[[gnu::always_inline]] inline ValueScan scan_loop(const T* v, std::size_t n, float* out) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double lo = kInf, hi = -kInf;
  int inexact = 0;
  if (out) {
#pragma omp simd reduction(min : lo) reduction(max : hi) reduction(| : inexact)
    for (std::size_t r = 0; r < n; ++r) {
      const double x = (double)v[r];
      const float f = (float)x;
      out[r] = f;
      const bool num = x == x;
      const double a = num ? x : kInf, b = num ? x : -kInf;
      lo = a < lo ? a : lo;
      hi = b > hi ? b : hi;
      inexact |= (int)((double)f != x) & (int)num;
    }
  } else {
#pragma omp simd reduction(min : lo) reduction(max : hi) reduction(| : inexact)
    for (std::size_t r = 0; r < n; ++r) {
      const double x = (double)v[r];
      const bool num = x == x;
      const double a = num ? x : kInf, b = num ? x : -kInf;
      lo = a < lo ? a : lo;
      hi = b > hi ? b : hi;
      inexact |= (int)((double)(float)x != x) & (int)num;
    }
  }
  ValueScan s;
  s.inexact = inexact != 0;
  s.infinite = lo == -kInf || hi == kInf;
  if (!s.infinite) {
    s.lo = lo;
    s.hi = hi;
    return s;
  }
  for (std::size_t r = 0; r < n; ++r) {   // rare: the finite values' range again
    const double x = (double)v[r];
    if (x - x == 0.0) {
      s.lo = std::min(s.lo, x);
      s.hi = std::max(s.hi, x);
    }
  }
  return s;
}
AT_CLONES ValueScan scan_doubles(const double* v, std::size_t n, float* out) { return scan_loop(v, n, out); }
AT_CLONES ValueScan scan_floats(const float* v, std::size_t n, float* out) { return scan_loop(v, n, out); }

// Fills the column from n values get(r) (double, NaN = missing): the range, and the values as they
// are in float32 (origin 0) in one pass; a second pass for the offsets from another origin where
// the values are not all float32 as they are (or a given origin is not 0). The values go to `dst`
// when given (n floats the caller owns: the column is `external` to them), else Column::values.
template <class Get>
void store_values(Column& out, std::size_t n, Get get, double given_origin, bool keep_doubles, float* dst,
                  const double* contiguous = nullptr) {
  out.values.clear();
  float* vals = dst;
  if (!vals) {
    out.values.resize(n);
    vals = out.values.data();
  }
  const bool origin_zero = !(given_origin == given_origin) || given_origin == 0.0;
  // The range, and whether a value is not a float32 as it is (with none, origin 0 changes nothing).
  ValueScan scan;
  if (contiguous) {
    scan = scan_doubles(contiguous, n, origin_zero ? vals : nullptr);
  } else {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    double lo = kInf, hi = -kInf;
    int inexact = 0, infinite = 0;
    // Branch-free with the order of the min, max and or free (no NaN reaches them), so that it vectorizes.
#pragma omp simd reduction(min : lo) reduction(max : hi) reduction(| : inexact, infinite)
    for (std::size_t r = 0; r < n; ++r) {
      const double v = get(r);
      const float f = (float)v;
      if (origin_zero) vals[r] = f;
      const bool finite = v - v == 0.0;
      const double a = finite ? v : kInf, b = finite ? v : -kInf;
      lo = a < lo ? a : lo;
      hi = b > hi ? b : hi;
      inexact |= (int)((double)f != v) & (int)(v == v);
      infinite |= (int)!finite & (int)(v == v);
    }
    scan.lo = lo;
    scan.hi = hi;
    scan.inexact = inexact != 0;
    scan.infinite = infinite != 0;
  }
  const double lo = scan.lo, hi = scan.hi;
  const bool float_exact = !scan.inexact;
  out.seen.all_float32 = float_exact;
  out.seen.lo = lo;
  out.seen.hi = hi;
  out.seen.infinite = scan.infinite;
  out.origin = given_origin == given_origin ? given_origin : float_exact || !(lo <= hi) ? 0.0 : choose_origin(lo, hi);
  bool exact = float_exact;   // the values written above are the offsets from origin 0
  if (!(origin_zero && out.origin == 0.0)) {
    exact = true;
    for (std::size_t r = 0; r < n; ++r) {
      const double d = get(r) - out.origin;
      const float f = (float)d;
      vals[r] = f;
      exact &= (double)f == d || d != d;
    }
  }
  out.exact = exact;
  out.doubles = {};
  out.external = dst;   // (none without dst: values holds them)
  out.external_rows = dst ? n : 0;
  if (!exact && keep_doubles) {   // the offsets do not hold every value: keep them as read (Column::doubles)
    std::vector<double> keep(n);
    for (std::size_t r = 0; r < n; ++r) keep[r] = get(r);
    out.doubles = DoubleValues::owning(std::move(keep));
  }
}
}  // namespace

ValueScan scan_values(const double* values, std::size_t n, float* out) { return scan_doubles(values, n, out); }
ValueScan scan_values(const float* values, std::size_t n, float* out) { return scan_floats(values, n, out); }


void set_values(Column& column, const double* values, std::size_t n, std::ptrdiff_t stride, double origin,
                bool keep_doubles, float* dst) {
  if (stride == 1)   // the common case, compiled for contiguous loads
    store_values(column, n, [&](std::size_t r) { return values[r]; }, origin, keep_doubles, dst, values);
  else
    store_values(column, n, [&](std::size_t r) { return values[(std::ptrdiff_t)r * stride]; }, origin, keep_doubles, dst);
}

void set_values(Column& column, const std::vector<double>& values) {
  store_values(column, values.size(), [&](std::size_t r) { return values[r]; },
               std::numeric_limits<double>::quiet_NaN(), true, nullptr);
}

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kNaNd = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------------------------------------
// Numbers

enum class NumResult { Ok, Empty, NotNumber, OutOfRange };

// Decimal exponent of the leading significant digit of a text that std::from_chars accepted as a
// float but reported out of range: > 0 means overflow, < 0 underflow (the two are far apart).
long magnitude_exponent(std::string_view s) {
  std::size_t i = 0;
  if (i < s.size() && (s[i] == '-' || s[i] == '+')) ++i;
  long int_digits = 0;       // digits before the point, counted from the first non-zero one
  long leading_frac_zeros = 0;
  bool seen_nonzero = false;
  for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i) {
    if (s[i] != '0') seen_nonzero = true;
    if (seen_nonzero) ++int_digits;
  }
  if (i < s.size() && s[i] == '.') {
    ++i;
    for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i) {
      if (s[i] != '0') seen_nonzero = true;
      if (!seen_nonzero) ++leading_frac_zeros;
    }
  }
  long exp = 0;
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    bool neg = false;
    if (i < s.size() && (s[i] == '-' || s[i] == '+')) neg = s[i++] == '-';
    for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i)
      if (exp < 100000000) exp = exp * 10 + (s[i] - '0');
    if (neg) exp = -exp;
  }
  long mag = int_digits > 0 ? int_digits - 1 : -(leading_frac_zeros + 1);
  return mag + exp;
}

// A number in double. Beyond float32's range is out of range (the offsets are float32); too small
// for double is a signed zero. Inlined into the field loop of csv_pass (it is most of the work).
[[gnu::always_inline]] inline NumResult parse_number(std::string_view s, double& out) {
  if (s.empty()) {
    out = kNaNd;
    return NumResult::Empty;
  }
  const char* b = s.data();
  const char* e = b + s.size();
  {
    // The common case first: [+-]digits[.digits] with at most 15 digits in all. Then the digits are
    // an integer m < 10^15 < 2^53 and the value m / 10^k one correctly rounded division of exact
    // doubles (Clinger's fast path): the double std::from_chars gives, at a fraction of its cost.
    static constexpr double kPow10[] = {1e0, 1e1, 1e2,  1e3,  1e4,  1e5,  1e6, 1e7,
                                        1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
    const char* p = b;
    const bool neg = *p == '-';
    p += neg || *p == '+';
    const char* digits = p;
    std::uint64_t m = 0;
    while (p < e && unsigned(*p - '0') < 10) m = m * 10 + unsigned(*p++ - '0');
    std::size_t n = std::size_t(p - digits), frac = 0;
    bool plain = n > 0;
    if (plain && p < e && *p == '.') {
      const char* f = ++p;
      while (p < e && unsigned(*p - '0') < 10) m = m * 10 + unsigned(*p++ - '0');
      frac = std::size_t(p - f);
      n += frac;
      plain = frac > 0;   // "1.": left to from_chars
    }
    if (plain && p == e && n <= 15) {
      const double v = frac ? double(m) / kPow10[frac] : double(m);
      out = neg ? -v : v;
      return NumResult::Ok;
    }
  }
  // std::from_chars takes no '+'; allow one, but not "+-1" or "++1".
  if (*b == '+' && s.size() > 1 && b[1] != '-' && b[1] != '+') ++b;
  double v;
  auto r = std::from_chars(b, e, v, std::chars_format::general);
  if (r.ptr != e) return NumResult::NotNumber;
  if (r.ec == std::errc()) {
    if (std::fabs(v) > std::numeric_limits<float>::max() && std::isfinite(v)) {
      out = kNaNd;
      return NumResult::OutOfRange;
    }
    out = v != v ? kNaNd : v;
    return NumResult::Ok;
  }
  if (r.ec == std::errc::result_out_of_range) {
    if (magnitude_exponent(std::string_view(b, std::size_t(e - b))) < 0) {
      out = *b == '-' ? -0.0 : 0.0;
      return NumResult::Ok;
    }
    out = kNaNd;
    return NumResult::OutOfRange;
  }
  return NumResult::NotNumber;
}

// The spellings of a missing value that pandas' read_csv knows by default (STR_NA_VALUES in
// pandas/_libs/parsers.pyx), case-sensitive, and the empty field.
inline bool is_default_na(std::string_view s) {
  if (s.empty()) return true;
  if (s.size() > 8) return false;
  switch (s[0]) {   // a quick no for most text: every spelling starts with one of these
    case '#': return s == "#N/A" || s == "#N/A N/A" || s == "#NA";
    case '-': return s == "-1.#IND" || s == "-1.#QNAN" || s == "-NaN" || s == "-nan";
    case '1': return s == "1.#IND" || s == "1.#QNAN";
    case '<': return s == "<NA>";
    case 'N': return s == "N/A" || s == "NA" || s == "NULL" || s == "NaN" || s == "None";
    case 'n': return s == "n/a" || s == "nan" || s == "null";
    default: return false;
  }
}

// `n` decimal digits of s at `pos` into `out`; false if s has not that many there.
inline bool read_digits(std::string_view s, std::size_t pos, std::size_t n, int& out) {
  if (pos > s.size() || s.size() - pos < n) return false;
  int v = 0;
  for (std::size_t i = pos; i < pos + n; ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    v = v * 10 + (s[i] - '0');
  }
  out = v;
  return true;
}

}  // namespace

bool parse_time(std::string_view s, double& seconds) {
  // YYYY-MM-DD
  int y, mo, d;
  if (!read_digits(s, 0, 4, y) || s.size() < 10 || s[4] != '-' || !read_digits(s, 5, 2, mo) || s[7] != '-' ||
      !read_digits(s, 8, 2, d))
    return false;
  namespace ch = std::chrono;
  const ch::year_month_day ymd{ch::year{y}, ch::month{unsigned(mo)}, ch::day{unsigned(d)}};
  if (!ymd.ok()) return false;   // month 1-12, day within the month (proleptic Gregorian leap years)
  std::int64_t whole = std::int64_t(ch::sys_days(ymd).time_since_epoch().count()) * 86400;
  double frac = 0;
  std::size_t i = 10;
  if (i < s.size()) {
    // [T ]hh:mm[:ss[.f]][Z|+hh:mm|-hh:mm]
    if (s[i] != 'T' && s[i] != 't' && s[i] != ' ') return false;
    int h, mi, sec = 0;
    if (!read_digits(s, i + 1, 2, h) || s.size() < i + 6 || s[i + 3] != ':' || !read_digits(s, i + 4, 2, mi) ||
        h > 23 || mi > 59)
      return false;
    i += 6;
    if (i < s.size() && s[i] == ':') {
      if (!read_digits(s, i + 1, 2, sec) || sec > 59) return false;
      i += 3;
      if (i < s.size() && s[i] == '.') {
        // Digits beyond the 18th are below double's resolution of any time: read, not kept.
        static constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8, 1e9,
                                            1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18};
        const std::size_t start = ++i;
        std::uint64_t num = 0;
        int kept = 0;
        for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i) {
          if (kept < 18) {
            num = num * 10 + std::uint64_t(s[i] - '0');
            ++kept;
          }
        }
        if (i == start) return false;
        frac = double(num) / kPow10[kept];
      }
    }
    whole += std::int64_t(h) * 3600 + mi * 60 + sec;
    if (i < s.size() && (s[i] == 'Z' || s[i] == 'z')) {
      ++i;
    } else if (i < s.size() && (s[i] == '+' || s[i] == '-')) {
      int oh, om;
      if (!read_digits(s, i + 1, 2, oh) || s.size() < i + 6 || s[i + 3] != ':' || !read_digits(s, i + 4, 2, om) ||
          oh > 23 || om > 59)
        return false;
      const std::int64_t offset = std::int64_t(oh) * 3600 + om * 60;   // local time = UTC + offset
      whole += s[i] == '+' ? -offset : offset;
      i += 6;
    }
    if (i != s.size()) return false;
  }
  seconds = double(whole) + frac;   // one rounding: whole seconds are exact in double
  return true;
}

std::string format_time(double seconds) {
  char buf[64];
  // Years 0000..9999: -62167219200 .. 253402300799 s.
  if (!(seconds >= -62167219200.0 && seconds < 253402300800.0)) {
    std::snprintf(buf, sizeof buf, "%.17g", seconds);
    return buf;
  }
  double whole_d = std::floor(seconds);
  long long micro = std::llround((seconds - whole_d) * 1e6);
  if (micro >= 1000000) {
    whole_d += 1;
    micro -= 1000000;
  }
  const auto whole = (long long)whole_d;
  long long days = whole / 86400, secs = whole % 86400;
  if (secs < 0) {
    secs += 86400;
    days -= 1;
  }
  namespace ch = std::chrono;
  const ch::year_month_day ymd{ch::sys_days{ch::days{days}}};
  const int n = std::snprintf(buf, sizeof buf, "%04d-%02u-%02u", int(ymd.year()), unsigned(ymd.month()),
                              unsigned(ymd.day()));
  std::string out(buf, std::size_t(n));
  if (secs == 0 && micro == 0) return out;
  std::snprintf(buf, sizeof buf, "T%02lld:%02lld:%02lld", secs / 3600, secs % 3600 / 60, secs % 60);
  out += buf;
  if (micro) {
    std::snprintf(buf, sizeof buf, ".%06lld", micro);
    std::string f = buf;
    while (f.back() == '0') f.pop_back();
    out += f;
  }
  return out + "Z";
}

namespace {

// ---------------------------------------------------------------------------------------------
// Bytes

// True when every byte is printable ASCII, tab, CR or LF: nothing further to check (the usual case,
// found in one fast scan).
bool plain_ascii(const char* p, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = (unsigned char)p[i];
    if (c >= 0x7f || (c < 0x20 && c != '\t' && c != '\n' && c != '\r')) return false;
  }
  return true;
}

// What is wrong with the bytes of a field, or "" when it is valid UTF-8 without control bytes
// (tab, CR and LF allowed). UTF-8 as RFC 3629: no overlong forms, no surrogates, at most U+10FFFF.
std::string bad_bytes(std::string_view s) {
  auto hex = [](unsigned char c) {
    const char* d = "0123456789abcdef";
    return std::string("0x") + d[c >> 4] + d[c & 15];
  };
  for (std::size_t i = 0; i < s.size();) {
    const unsigned char c = (unsigned char)s[i];
    if (c < 0x80) {
      if ((c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7f)
        return "stray control byte " + hex(c) + " at byte " + std::to_string(i + 1) + " of the field";
      ++i;
      continue;
    }
    std::size_t len = c >= 0xc2 && c <= 0xdf ? 2 : c >= 0xe0 && c <= 0xef ? 3 : c >= 0xf0 && c <= 0xf4 ? 4 : 0;
    bool ok = len > 0 && i + len <= s.size();
    for (std::size_t k = 1; ok && k < len; ++k) ok = ((unsigned char)s[i + k] & 0xc0) == 0x80;
    if (ok && len >= 3) {
      const unsigned char d = (unsigned char)s[i + 1];
      if (c == 0xe0 && d < 0xa0) ok = false;        // overlong
      if (c == 0xed && d >= 0xa0) ok = false;       // UTF-16 surrogate
      if (c == 0xf0 && d < 0x90) ok = false;        // overlong
      if (c == 0xf4 && d >= 0x90) ok = false;       // beyond U+10FFFF
    }
    if (!ok) return "invalid UTF-8 (byte " + hex(c) + " at byte " + std::to_string(i + 1) + " of the field)";
    i += len;
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// CSV records

struct CsvError {
  std::size_t line;
  std::string what;
};

// One field of the record being read: a view into the input, or (for quoted fields with ""
// escapes) a range of the scratch string, resolved once the record is complete.
struct RawField {
  const char* ptr;  // nullptr: in scratch at [offset, offset + len)
  std::size_t offset;
  std::size_t len;
};

// The end of an unquoted field: the first delimiter, CR or LF from q on. Called with a constant ','
// for the usual file, the compiler tests the three characters in one step: with the delimiter a
// variable, reading the first 300,000 rows of flights-3m took 16% more instructions in
// RecordReader::read (callgrind: 216 M against 186 M; this way 188 M, a ';' file 5% more in all).
[[gnu::always_inline]] inline const char* field_end(const char* q, const char* end, char d) {
  while (q < end && *q != d && *q != '\n' && *q != '\r') ++q;
  return q;
}

class RecordReader {
 public:
  // `delimiter` separates fields (',' unless LoadOptions::delimiter says otherwise). Spaces and tabs
  // around fields are blanks, but for the one that is the delimiter.
  RecordReader(const char* data, std::size_t size, char delimiter = ',', std::size_t first_line = 1)
      : p_(data), end_(data + size), delim_(delimiter), line_(first_line) {}

  bool at_end() const { return p_ >= end_; }
  std::size_t line() const { return line_; }
  const char* position() const { return p_; }
  // The quotes read as quotes so far (opening, closing, escaped): all the input's when it is RFC 4180.
  std::size_t quotes() const { return quotes_; }

  // Skips lines that are empty or hold only spaces and tabs. Returns false at the end of input.
  bool skip_blank_lines() {
    while (p_ < end_) {
      const char* q = p_;
      while (q < end_ && is_blank(*q)) ++q;
      if (q == end_) {
        p_ = q;
        break;
      }
      if (*q == '\n') {
        p_ = q + 1;
        ++line_;
      } else if (*q == '\r') {
        p_ = q + 1;
        if (p_ < end_ && *p_ == '\n') ++p_;
        ++line_;
      } else {
        return true;
      }
    }
    return false;
  }

  // Reads one record into `fields` (views valid until the next call), keeping at most `keep`
  // fields (a record of millions of fields costs no memory); fields_read() says how many it had.
  // Call after skip_blank_lines() returned true. Returns the line the record started on.
  std::size_t read(std::vector<std::string_view>& fields, std::size_t keep = SIZE_MAX) {
    const char d = delim_;
    const std::size_t start_line = line_;
    raw_.clear();
    scratch_.clear();
    count_ = 0;
    for (;;) {
      if (raw_.size() > keep) {
        if (!raw_.back().ptr) scratch_.resize(raw_.back().offset);
        raw_.pop_back();
      }
      ++count_;
      // Leading blanks.
      const char* q = p_;
      while (q < end_ && is_blank(*q)) ++q;
      if (q < end_ && *q == '"') {
        read_quoted(q + 1, start_line);
      } else {
        // Unquoted: up to the next delimiter or line end.
        const char* f = p_;
        q = d == ',' ? field_end(f, end_, ',') : field_end(f, end_, d);
        const char* fe = q;
        while (f < fe && is_blank(*f)) ++f;
        while (fe > f && is_blank(fe[-1])) --fe;
        raw_.push_back({f, 0, std::size_t(fe - f)});
        p_ = q;
      }
      // Now at a delimiter, a line end or the end of input.
      if (p_ >= end_) break;
      char c = *p_++;
      if (c == d) continue;
      if (c == '\r' && p_ < end_ && *p_ == '\n') ++p_;
      ++line_;
      break;
    }
    if (raw_.size() > keep) raw_.pop_back();
    fields.clear();
    for (const RawField& r : raw_)
      fields.emplace_back(r.ptr ? r.ptr : scratch_.data() + r.offset, r.len);
    return start_line;
  }
  std::size_t fields_read() const { return count_; }

 private:
  // `q` is just past the opening quote. Leaves p_ at the character after the field.
  void read_quoted(const char* q, std::size_t start_line) {
    const char* seg = q;
    bool escaped = false;
    std::size_t offset = scratch_.size();
    for (;;) {
      const char* quote = static_cast<const char*>(std::memchr(q, '"', std::size_t(end_ - q)));
      if (!quote) {
        throw CsvError{start_line, "unterminated quoted field (the quote opened on line " +
                                       std::to_string(line_) + " is never closed)"};
      }
      line_ += std::size_t(std::count(q, quote, '\n'));
      if (quote + 1 < end_ && quote[1] == '"') {
        quotes_ += 2;
        // An escaped quote: keep the text so far and one quote.
        scratch_.append(seg, std::size_t(quote + 1 - seg));
        escaped = true;
        q = seg = quote + 2;
        continue;
      }
      if (escaped) {
        scratch_.append(seg, std::size_t(quote - seg));
        raw_.push_back({nullptr, offset, scratch_.size() - offset});
      } else {
        raw_.push_back({seg, 0, std::size_t(quote - seg)});
      }
      q = quote + 1;
      quotes_ += 2;   // the opening and the closing one
      break;
    }
    while (q < end_ && is_blank(*q)) ++q;
    if (q < end_ && *q != delim_ && *q != '\n' && *q != '\r') {
      const unsigned char u = (unsigned char)*q;
      const char* d = "0123456789abcdef";
      throw CsvError{line_, "unexpected character " +
                                (u >= 0x20 && u < 0x7f ? "'" + std::string(1, *q) + "'"
                                                       : std::string("0x") + d[u >> 4] + d[u & 15]) +
                                " after a closing quote (a quote inside a quoted field is written \"\")"};
    }
    p_ = q;
  }

  // Blanks are rare: the delimiter is looked at only for a space or a tab.
  bool is_blank(char c) const { return (c == ' ' || c == '\t') && c != delim_; }

  const char* p_;
  const char* end_;
  char delim_;
  std::size_t line_ = 1;
  std::size_t count_ = 0;
  std::size_t quotes_ = 0;
  std::vector<RawField> raw_;
  std::string scratch_;
};

// ---------------------------------------------------------------------------------------------
// CSV columns

constexpr std::size_t kMaxColumns = std::size_t(1) << 20;

constexpr std::uint32_t kNoCode = std::numeric_limits<std::uint32_t>::max();
constexpr std::size_t kMaxCategories = std::size_t(1) << 24;  // codes stay exact in float32

struct ColumnState {
  bool is_string = false;
  bool stored = false;            // a value stored this pass that a string column would read otherwise
  bool number = false;            // a number read (not NaN): no dates in this column
  bool time = false;              // a date read: no numbers in this column
  std::vector<double> values;     // numeric or time column
  std::vector<std::uint32_t> ids; // string column: first-appearance ids, kNoCode = missing
  std::unordered_map<std::string_view, std::uint32_t> index;
  std::vector<std::string_view> names;  // by first-appearance id
  std::vector<std::size_t> first_line;  // by first-appearance id: the line it first appears on
  std::size_t range_line = 0;     // first value out of float32 range (0: none)
  std::string range_text;
};

std::string csv_where(const std::string& source, std::size_t line) {
  return source + ":" + std::to_string(line) + ": ";
}

std::string column_label(const std::string& name, std::size_t index) {
  return "column '" + name + "' (" + std::to_string(index + 1) + ")";
}

// The warning for a string column of numbers (or dates) but for a few fields (the dialect at the
// top), or "" when there is none. `count[id]` is how often the string of first-appearance id `id`
// appears.
std::string mostly_numeric_warning(const ColumnState& col, const std::vector<std::size_t>& count,
                                   const std::string& source, const std::string& label) {
  std::size_t present = 0;
  for (std::size_t n : count) present += n;
  const std::size_t limit = std::max<std::size_t>(10, present / 100);
  // Kinds by id: 0 other text, 1 a number, 2 a date. Stops as soon as the other text is too much
  // (at once for most string columns: a few parse_number calls that fail at the first byte).
  const std::size_t k = col.names.size();
  std::vector<unsigned char> kind(k);
  std::size_t numbers = 0, times = 0, others = 0;
  for (std::size_t id = 0; id < k; ++id) {
    double v;
    const NumResult r = parse_number(col.names[id], v);
    if (r == NumResult::Ok || r == NumResult::OutOfRange) {
      kind[id] = 1;
      numbers += count[id];
    } else if (parse_time(col.names[id], v)) {
      kind[id] = 2;
      times += count[id];
    } else {
      others += count[id];
      if (others > limit) return "";
    }
  }
  const unsigned char major = numbers >= times ? 1 : 2;
  const std::size_t good = std::max(numbers, times);
  const std::size_t bad = present - good;
  if (bad == 0 || bad > limit || bad >= good) return "";
  std::string first, list;
  std::size_t first_line = 0, distinct = 0;
  for (std::size_t id = 0; id < k; ++id) {
    if (kind[id] == major) continue;
    if (distinct == 0) {
      first = std::string(col.names[id]);
      first_line = col.first_line[id];
    }
    if (distinct < 5) list += (distinct ? "," : "") + std::string(col.names[id]);
    ++distinct;
  }
  const char* what = bad == 1 ? (major == 1 ? " values is not a number" : " values is not a date")
                              : (major == 1 ? " values are not numbers" : " values are not dates");
  std::string msg = source + ": " + label + " is read as strings (categories): " + std::to_string(bad) + " of its " +
                    std::to_string(present) + what + ", the first '" + first + "' on line " +
                    std::to_string(first_line) + ". To read them as missing values, use --na-values" +
                    (list[0] == '-' ? "=" : " ") + list;
  if (distinct > 5) msg += ",... (" + std::to_string(distinct) + " distinct values)";
  return msg;
}

// For a header read as the one field `field`: when it is unquoted and holds ';', tabs or '|', the
// sentence that names the delimiter the file seems to use (the one it holds most often); else "".
std::string delimiter_hint(std::string_view field, const char* data, std::size_t size) {
  std::less<const char*> before;
  const bool in_input = !before(field.data(), data) && before(field.data(), data + size);
  if (!in_input || (field.data() > data && field.data()[-1] == '"')) return "";   // quoted: one field meant
  char best = 0;
  std::size_t most = 0;
  for (char c : {';', '\t', '|'}) {
    const std::size_t n = std::size_t(std::count(field.begin(), field.end(), c));
    if (n > most) {
      best = c;
      most = n;
    }
  }
  if (!best) return "";
  std::string shown;
  for (char c : field.substr(0, 60)) shown += c == '\t' ? std::string("\\t") : std::string(1, c);
  if (field.size() > 60) shown += "...";
  const std::string name = best == '\t' ? "tab" : std::string("'") + best + "'";
  const std::string option = best == '\t' ? "--delimiter tab" : std::string("--delimiter '") + best + "'";
  return "the header is one field, '" + shown + "', holding " + name + " " + std::to_string(most) +
         (most == 1 ? " time" : " times") + ": the file looks " + name + "-separated; give " + option +
         " (or --delimiter ',' to read it as one column)";
}

// One pass over the data rows. `string_cols` are the columns known to be strings. Returns false
// when a column that had stored values turned out to be a string column: `string_cols` is then
// updated, and the pass must be repeated.
bool csv_pass(const char* data, std::size_t size, const RecordReader& body, const std::string& source,
              const LoadOptions& options, const std::vector<std::string>& names, std::vector<bool>& string_cols,
              std::size_t row_hint, bool check_bytes, Table& table, const std::vector<double>* origins = nullptr,
              std::size_t* quotes = nullptr) {
  const std::size_t ncols = names.size();
  std::vector<ColumnState> cols(ncols);
  std::deque<std::string> owned;  // string values unescaped from quoted fields
  for (std::size_t c = 0; c < ncols; ++c) {
    cols[c].is_string = string_cols[c];
    if (cols[c].is_string)
      cols[c].ids.reserve(row_hint);
    else
      cols[c].values.reserve(row_hint);
  }

  // The extra missing-value spellings (LoadOptions::na_values).
  const std::unordered_set<std::string_view> extra_na(options.na_values.begin(), options.na_values.end());
  const bool any_extra_na = !extra_na.empty();

  RecordReader reader = body;  // positioned after the header
  bool retry = false;
  std::size_t rows = 0, skipped = 0;
  std::vector<std::string_view> fields;
  fields.reserve(ncols + 4);

  while (reader.skip_blank_lines()) {
    std::size_t line;
    try {
      line = reader.read(fields, ncols);
    } catch (CsvError& e) {
      throw InputError(csv_where(source, e.line) + e.what);
    }
    if (reader.fields_read() != ncols) {
      if (options.bad_rows == BadRows::Skip) {
        ++skipped;
        continue;
      }
      throw InputError(csv_where(source, line) + "expected " + std::to_string(ncols) + " fields, found " +
                       std::to_string(reader.fields_read()) +
                       " (give --bad-rows skip to drop such rows)");
    }
    if (check_bytes) {
      std::string bad;
      std::size_t bad_col = 0;
      for (std::size_t c = 0; c < ncols && bad.empty(); ++c) {
        bad = bad_bytes(fields[c]);
        bad_col = c;
      }
      if (!bad.empty()) {
        if (options.bad_rows == BadRows::Skip) {
          ++skipped;
          continue;
        }
        throw InputError(csv_where(source, line) + column_label(names[bad_col], bad_col) + ": " + bad +
                         " (give --bad-rows skip to drop such rows)");
      }
    }
    for (std::size_t c = 0; c < ncols; ++c) {
      ColumnState& col = cols[c];
      std::string_view f = fields[c];
      if (!col.is_string) {
        if (any_extra_na && extra_na.count(f)) {
          col.values.push_back(kNaNd);
          continue;
        }
        double v;
        NumResult r = parse_number(f, v);
        if (r == NumResult::Ok) {
          if (v != v) {
            // "nan" in any case: missing, in a time column too; "NAN" is a category in a string column.
            col.values.push_back(kNaNd);
            col.stored |= !is_default_na(f);
            continue;
          }
          if (!col.time) {
            col.values.push_back(v);
            col.stored = col.number = true;
            continue;
          }
        } else if (r == NumResult::Empty) {
          col.values.push_back(kNaNd);
          continue;
        } else if (r == NumResult::OutOfRange) {
          if (!col.time) {
            if (!col.range_line) {
              col.range_line = line;
              col.range_text = std::string(f);
            }
            col.values.push_back(kNaNd);
            col.stored = col.number = true;
            continue;
          }
        } else if (is_default_na(f)) {
          col.values.push_back(kNaNd);
          continue;
        } else if (!col.number && parse_time(f, v)) {   // dates only where numbers fail
          col.values.push_back(v);
          col.stored = col.time = true;
          continue;
        }
        // Not a number, or a number among dates: a string column from now on.
        string_cols[c] = true;
        col.is_string = true;
        if (col.stored) {
          retry = true;  // its values need their text back: parse again
        } else {
          col.ids.reserve(row_hint);
          col.ids.assign(col.values.size(), kNoCode);
        }
        col.values = std::vector<double>();
        col.range_line = 0;
        col.number = col.time = false;
      }
      if (retry) continue;  // this pass only checks the types now
      if (is_default_na(f) || (any_extra_na && extra_na.count(f))) {
        col.ids.push_back(kNoCode);
        continue;
      }
      auto it = col.index.find(f);
      if (it != col.index.end()) {
        col.ids.push_back(it->second);
        continue;
      }
      if (col.names.size() >= kMaxCategories) {
        throw InputError(csv_where(source, line) + column_label(names[c], c) + " has more than " +
                         std::to_string(kMaxCategories) +
                         " distinct strings; their codes would not be exact as float32");
      }
      // Views into the input live as long as the parse; unescaped text needs a home.
      std::less<const char*> before;
      if (before(f.data(), data) || !before(f.data(), data + size)) f = owned.emplace_back(f);
      std::uint32_t id = std::uint32_t(col.names.size());
      col.names.push_back(f);
      col.first_line.push_back(line);
      col.index.emplace(f, id);
      col.ids.push_back(id);
    }
    ++rows;
  }
  if (retry) return false;
  if (quotes) *quotes = reader.quotes();

  for (std::size_t c = 0; c < ncols; ++c) {
    if (!cols[c].is_string && cols[c].range_line) {
      throw InputError(csv_where(source, cols[c].range_line) + column_label(names[c], c) + ": value '" +
                       cols[c].range_text + "' is out of the float32 range (about ±3.4e38)");
    }
  }

  table.rows = rows;
  table.skipped_rows = skipped;
  table.columns.resize(ncols);
  for (std::size_t c = 0; c < ncols; ++c) {
    ColumnState& col = cols[c];
    Column& out = table.columns[c];
    out.name = names[c];
    if (!col.is_string) {
      out.time = col.time;
      set_values(out, col.values.data(), col.values.size(), 1, origins && c < origins->size() ? (*origins)[c] : kNaNd);
      out.seen.numbers = col.number;
      out.seen.times = col.time;
      col.values = std::vector<double>();
      continue;
    }
    out.seen.text = true;
    // Sorted dictionary; remap first-appearance ids to sorted ranks.
    const std::size_t k = col.names.size();
    std::vector<std::uint32_t> order(k);
    for (std::size_t i = 0; i < k; ++i) order[i] = std::uint32_t(i);
    std::sort(order.begin(), order.end(),
              [&](std::uint32_t a, std::uint32_t b) { return col.names[a] < col.names[b]; });
    std::vector<float> rank(k);
    out.categories.reserve(k);
    for (std::size_t r = 0; r < k; ++r) {
      rank[order[r]] = float(r);
      out.categories.emplace_back(col.names[order[r]]);
    }
    out.values.resize(col.ids.size());
    std::vector<std::size_t> count(k);
    for (std::size_t i = 0; i < col.ids.size(); ++i) {
      const std::uint32_t id = col.ids[i];
      if (id == kNoCode) {
        out.values[i] = kNaN;
      } else {
        out.values[i] = rank[id];
        ++count[id];
      }
    }
    std::string warning = mostly_numeric_warning(col, count, source, column_label(names[c], c));
    if (!warning.empty()) table.warnings.push_back(std::move(warning));
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Files

std::vector<char> read_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    int err = errno;
    throw InputError("cannot open '" + path + "': " + std::strerror(err));
  }
  struct stat st {};
  if (::fstat(::fileno(f), &st) == 0 && S_ISDIR(st.st_mode)) {
    std::fclose(f);
    throw InputError("cannot open '" + path + "': " + std::strerror(EISDIR));
  }
  // Regular files: read in one go (one byte more, to see the end). Pipes and the like: grow.
  const bool regular = S_ISREG(st.st_mode) && st.st_size > 0;
  std::vector<char> buf(regular ? std::size_t(st.st_size) + 1 : std::size_t(1) << 16);
  std::size_t used = 0;
  for (;;) {
    if (used == buf.size()) buf.resize(buf.size() * 2);
    std::size_t n = std::fread(buf.data() + used, 1, buf.size() - used, f);
    used += n;
    if (n == 0) break;
  }
  if (std::ferror(f)) {
    int err = errno;
    std::fclose(f);
    throw InputError("cannot read '" + path + "': " + std::strerror(err));
  }
  std::fclose(f);
  buf.resize(used);
  return buf;
}

// Decompresses a whole gzip file, including files of several concatenated gzip members.
std::vector<char> gunzip(const std::vector<char>& in, const std::string& path) {
  const auto* src = reinterpret_cast<const unsigned char*>(in.data());
  const std::size_t n = in.size();
  if (n == 0) throw InputError("'" + path + "' is truncated: the gzip file is empty");
  if (n < 2 || src[0] != 0x1f || src[1] != 0x8b)
    throw InputError("'" + path + "' is not gzip data (bad magic bytes); is it an uncompressed file named .gz?");

  std::vector<char> out;
  {
    // The trailer holds the last member's size modulo 2^32: a hint for the first allocation.
    std::size_t hint = 0;
    if (n >= 18) {
      hint = std::size_t(src[n - 4]) | std::size_t(src[n - 3]) << 8 | std::size_t(src[n - 2]) << 16 |
             std::size_t(src[n - 1]) << 24;
    }
    std::size_t guess = n * 4;
    if (hint >= n / 2 && hint <= n * 1100) guess = hint + 1;  // plausible (deflate tops out near 1032:1)
    out.resize(guess);
  }

  z_stream zs{};
  if (inflateInit2(&zs, 15 + 16) != Z_OK) throw std::bad_alloc();
  struct Guard {
    z_stream* z;
    ~Guard() { inflateEnd(z); }
  } guard{&zs};

  constexpr std::size_t kChunk = std::size_t(1) << 30;  // avail_in/avail_out are 32-bit
  std::size_t in_pos = 0, out_pos = 0;
  for (;;) {
    if (zs.avail_in == 0 && in_pos < n) {
      std::size_t take = std::min(kChunk, n - in_pos);
      zs.next_in = const_cast<Bytef*>(src + in_pos);
      zs.avail_in = uInt(take);
      in_pos += take;
    }
    if (out_pos == out.size()) out.resize(out.size() * 2);
    std::size_t room = std::min(kChunk, out.size() - out_pos);
    zs.next_out = reinterpret_cast<Bytef*>(out.data() + out_pos);
    zs.avail_out = uInt(room);
    int r = inflate(&zs, Z_NO_FLUSH);
    out_pos += room - zs.avail_out;
    if (r == Z_STREAM_END) {
      // Anything left: another member, zero padding, or garbage.
      std::size_t left_pos = in_pos - zs.avail_in;
      if (left_pos == n) break;
      if (n - left_pos >= 2 && src[left_pos] == 0x1f && src[left_pos + 1] == 0x8b) {
        if (inflateReset(&zs) != Z_OK) throw std::bad_alloc();
        continue;
      }
      if (std::all_of(src + left_pos, src + n, [](unsigned char c) { return c == 0; })) break;
      throw InputError("'" + path + "' is corrupt: " + std::to_string(n - left_pos) +
                       " bytes of trailing data after the gzip stream");
    }
    if (r == Z_MEM_ERROR) throw std::bad_alloc();
    if (r == Z_DATA_ERROR || r == Z_NEED_DICT || r == Z_STREAM_ERROR) {
      throw InputError("'" + path + "' is corrupt gzip data: " + (zs.msg ? zs.msg : "invalid stream") +
                       " (after " + std::to_string(out_pos) + " decompressed bytes)");
    }
    // Z_OK or Z_BUF_ERROR: out of input or out of room.
    if (zs.avail_in == 0 && in_pos == n && zs.avail_out != 0) {
      throw InputError("'" + path + "' is truncated: the gzip stream ends early (after " +
                       std::to_string(out_pos) + " decompressed bytes)");
    }
  }
  out.resize(out_pos);
  return out;
}

bool ends_with_nocase(const std::string& s, std::string_view suffix) {
  if (s.size() < suffix.size()) return false;
  for (std::size_t i = 0; i < suffix.size(); ++i) {
    char c = s[s.size() - suffix.size() + i];
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
    if (c != suffix[i]) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// NPY

struct NpyHeader {
  std::string descr;
  bool fortran = false;
  std::vector<std::uint64_t> shape;
};

// A parser for the Python dict literal of an NPY header: string keys; values are strings,
// True/False, integers or tuples of integers.
class PyDictParser {
 public:
  PyDictParser(std::string_view s, const std::string& source) : s_(s), source_(source) {}

  NpyHeader parse() {
    NpyHeader h;
    bool have_descr = false, have_fortran = false, have_shape = false;
    expect('{');
    skip_ws();
    while (peek() != '}') {
      std::string key = parse_string();
      expect(':');
      skip_ws();
      if (key == "descr") {
        if (peek() != '\'' && peek() != '"')
          fail("'descr' is not a simple dtype string (structured arrays are not supported)");
        h.descr = parse_string();
        have_descr = true;
      } else if (key == "fortran_order") {
        h.fortran = parse_bool();
        have_fortran = true;
      } else if (key == "shape") {
        h.shape = parse_tuple();
        have_shape = true;
      } else {
        skip_value();
      }
      skip_ws();
      if (peek() == ',') {
        ++i_;
        skip_ws();
      } else if (peek() != '}') {
        fail("expected ',' or '}'");
      }
    }
    if (!have_descr || !have_fortran || !have_shape)
      fail("the header lacks one of 'descr', 'fortran_order', 'shape'");
    return h;
  }

 private:
  [[noreturn]] void fail(const std::string& what) {
    throw InputError(source_ + ": bad NPY header: " + what + " (header: " + std::string(s_) + ")");
  }
  char peek() {
    if (i_ >= s_.size()) fail("unexpected end of header");
    return s_[i_];
  }
  void skip_ws() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) ++i_;
  }
  void expect(char c) {
    skip_ws();
    if (peek() != c) fail(std::string("expected '") + c + "'");
    ++i_;
  }
  std::string parse_string() {
    skip_ws();
    char q = peek();
    if (q != '\'' && q != '"') fail("expected a quoted string");
    ++i_;
    std::string out;
    while (peek() != q) {
      if (s_[i_] == '\\') {
        ++i_;
        peek();
      }
      out += s_[i_++];
    }
    ++i_;
    return out;
  }
  bool parse_bool() {
    skip_ws();
    if (s_.substr(i_, 4) == "True") {
      i_ += 4;
      return true;
    }
    if (s_.substr(i_, 5) == "False") {
      i_ += 5;
      return false;
    }
    fail("'fortran_order' is not True or False");
  }
  std::uint64_t parse_int() {
    skip_ws();
    std::uint64_t v = 0;
    auto r = std::from_chars(s_.data() + i_, s_.data() + s_.size(), v);
    if (r.ec != std::errc()) fail("a shape entry is not a non-negative integer");
    i_ = std::size_t(r.ptr - s_.data());
    if (i_ < s_.size() && (s_[i_] == 'L' || s_[i_] == 'l')) ++i_;  // Python 2 long
    return v;
  }
  std::vector<std::uint64_t> parse_tuple() {
    std::vector<std::uint64_t> out;
    expect('(');
    skip_ws();
    while (peek() != ')') {
      out.push_back(parse_int());
      skip_ws();
      if (peek() == ',') {
        ++i_;
        skip_ws();
      } else if (peek() != ')') {
        fail("expected ',' or ')' in 'shape'");
      }
    }
    ++i_;
    return out;
  }
  void skip_value() {
    skip_ws();
    char c = peek();
    if (c == '\'' || c == '"') {
      parse_string();
      return;
    }
    int depth = 0;
    while (i_ < s_.size()) {
      c = s_[i_];
      if (c == '(' || c == '[' || c == '{') ++depth;
      if (c == ')' || c == ']' || c == '}') {
        if (depth == 0) return;
        --depth;
      }
      if (c == ',' && depth == 0) return;
      if (c == '\'' || c == '"') {
        parse_string();
        continue;
      }
      ++i_;
    }
  }

  std::string_view s_;
  const std::string& source_;
  std::size_t i_ = 0;
};

enum class NpyKind { F, I, U, B };

template <class T>
T load_le(const unsigned char* p) {
  T v;
  if constexpr (std::endian::native == std::endian::little || sizeof(T) == 1) {
    std::memcpy(&v, p, sizeof(T));
  } else {
    unsigned char tmp[sizeof(T)];
    for (std::size_t i = 0; i < sizeof(T); ++i) tmp[i] = p[sizeof(T) - 1 - i];
    std::memcpy(&v, tmp, sizeof(T));
  }
  return v;
}

// Rows [begin, end) of an array of `rows` rows.
template <class T>
void npy_convert(const unsigned char* data, std::size_t rows, std::size_t cols, bool fortran, Table& t,
                 std::size_t begin, std::size_t end, const std::vector<double>& origins) {
  for (std::size_t c = 0; c < cols; ++c) {
    store_values(t.columns[c], end - begin, [&](std::size_t i) {
      const std::size_t r = begin + i;
      const std::size_t k = fortran ? c * rows + r : r * cols + c;
      return double(load_le<T>(data + k * sizeof(T)));
    }, c < origins.size() ? origins[c] : kNaNd, true, nullptr);
  }
}

struct NpyLayout {
  NpyKind kind = NpyKind::F;
  std::size_t item = 0, rows = 0, cols = 0;
  bool fortran = false;
  std::size_t data_start = 0;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

namespace {
// The header of a CSV, checked: its column names and a reader positioned after it.
struct ParsedHeader {
  RecordReader body;
  std::vector<std::string> names;
  std::size_t start;   // after the byte order mark
};

ParsedHeader parse_header(const char* data, std::size_t size, const std::string& source, const LoadOptions& options) {
  std::size_t start = 0;
  if (size >= 3 && std::memcmp(data, "\xEF\xBB\xBF", 3) == 0) start = 3;

  RecordReader header_reader(data + start, size - start, options.delimiter ? options.delimiter : ',');
  if (!header_reader.skip_blank_lines())
    throw InputError(source + ": empty file, expected a header row");
  std::vector<std::string_view> header_fields;
  std::size_t header_line;
  try {
    header_line = header_reader.read(header_fields, kMaxColumns);
  } catch (CsvError& e) {
    throw InputError(csv_where(source, e.line) + e.what);
  }
  if (header_reader.fields_read() > kMaxColumns)
    throw InputError(csv_where(source, header_line) + "the header has " + std::to_string(header_reader.fields_read()) +
                     " fields, more than the " + std::to_string(kMaxColumns) + " columns a table may have");
  if (!options.delimiter && header_reader.fields_read() == 1) {
    std::string hint = delimiter_hint(header_fields[0], data, size);
    if (!hint.empty()) throw InputError(csv_where(source, header_line) + hint);
  }
  std::vector<std::string> names;
  names.reserve(header_fields.size());
  for (std::size_t i = 0; i < header_fields.size(); ++i) {
    std::string bad = bad_bytes(header_fields[i]);
    if (!bad.empty())
      throw InputError(csv_where(source, header_line) + "header field " + std::to_string(i + 1) + ": " + bad);
    if (header_fields[i].empty())
      names.push_back("column_" + std::to_string(i + 1));
    else
      names.emplace_back(header_fields[i]);
  }
  {
    std::unordered_map<std::string_view, std::size_t> seen;
    for (std::size_t i = 0; i < names.size(); ++i) {
      auto [it, fresh] = seen.emplace(names[i], i);
      if (!fresh) {
        throw InputError(csv_where(source, header_line) + "duplicate column name '" + names[i] + "' (columns " +
                         std::to_string(it->second + 1) + " and " + std::to_string(i + 1) + ")");
      }
    }
  }
  return {header_reader, std::move(names), start};
}
}  // namespace

Table parse_csv(const char* data, std::size_t size, const std::string& source, const LoadOptions& options) {
  Table table;
  table.source = source;
  ParsedHeader h = parse_header(data, size, source, options);
  const bool check_bytes = !plain_ascii(data + h.start, size - h.start);
  table.columns.reserve(h.names.size());
  // A row count estimate for reserving: the number of line feeds (an upper bound, give or take
  // quoted newlines and a last line without one).
  const std::size_t row_hint =
      std::size_t(std::count(data + h.start, data + size, '\n')) + 1;
  std::vector<bool> string_cols(h.names.size(), false);
  while (!csv_pass(data, size, h.body, source, options, h.names, string_cols, row_hint, check_bytes, table)) {
  }
  return table;
}

CsvHeader read_csv_header(const char* data, std::size_t size, const std::string& source, const LoadOptions& options) {
  ParsedHeader h = parse_header(data, size, source, options);
  return {std::size_t(h.body.position() - data), h.body.line(), h.names.size()};
}

std::size_t csv_record_start(const char* data, std::size_t size, std::size_t pos, bool in_quotes) {
  if (pos >= size) return size;
  if (pos > 0 && data[pos - 1] == '\n' && !in_quotes) return pos;
  for (std::size_t i = pos; i < size; ++i) {
    if (data[i] == '"') in_quotes = !in_quotes;
    else if (data[i] == '\n' && !in_quotes) return i + 1;
  }
  return size;
}

Table parse_csv_part(const char* data, std::size_t size, const std::string& source, const LoadOptions& options,
                     std::size_t begin, std::size_t end, std::size_t first_line, const PartAgreement& agreed) {
  ParsedHeader h = parse_header(data, size, source, options);
  Table table;
  table.source = source;
  const std::size_t ncols = h.names.size();
  if (!agreed.text.empty() && agreed.text.size() != ncols) throw std::logic_error("parse_csv_part: agreement of another table");
  end = std::min(end, size);
  begin = std::min(std::max(begin, std::size_t(h.body.position() - data)), end);
  const RecordReader body(data + begin, end - begin, options.delimiter ? options.delimiter : ',', first_line);
  const bool check_bytes = !plain_ascii(data + begin, end - begin);
  const std::size_t row_hint = std::size_t(std::count(data + begin, data + end, '\n')) + 1;
  std::vector<bool> string_cols(ncols, false);
  for (std::size_t c = 0; c < agreed.text.size(); ++c) string_cols[c] = agreed.text[c] != 0;
  std::size_t quotes = 0;
  while (!csv_pass(data, size, body, source, options, h.names, string_cols, row_hint, check_bytes, table,
                   agreed.origins.empty() ? nullptr : &agreed.origins, &quotes)) {
  }
  // A quote inside an unquoted field (5" for inches) is data, so counting quotes from the start of
  // the body does not tell whether a byte is inside a quoted field: the cut may have fallen inside one.
  const bool whole = begin == std::size_t(h.body.position() - data) && end == size;
  if (!whole && quotes != std::size_t(std::count(data + begin, data + end, '"'))) {
    const std::size_t last = first_line + std::size_t(std::count(data + begin, data + end, '\n'));
    throw InputError(source + ": lines " + std::to_string(first_line) + "-" + std::to_string(last) +
                     " hold a quote inside an unquoted field; such a file cannot be cut into parts at record "
                     "boundaries by counting quotes: read it in one process (one rank), or quote that field");
  }
  return table;
}

void recode_categories(Column& column, const std::vector<std::string>& all) {
  std::vector<float> code(column.categories.size());
  for (std::size_t k = 0; k < column.categories.size(); ++k) {
    auto it = std::lower_bound(all.begin(), all.end(), column.categories[k]);
    if (it == all.end() || *it != column.categories[k]) throw std::logic_error("recode_categories: not a superset");
    code[k] = float(it - all.begin());
  }
  for (float& v : column.values)
    if (v == v) v = code[(std::size_t)v];
  column.categories = all;
}

// NPY: versions 1.0, 2.0 and 3.0; little-endian (or one-byte) bool, integer and float dtypes;
// 1-D arrays (one column) and 2-D arrays (rows x columns), in C or Fortran (column-major) order.
// Columns are named c0, c1, ...
namespace {
NpyLayout npy_layout(const char* data, std::size_t size, const std::string& source) {
  const auto* u = reinterpret_cast<const unsigned char*>(data);
  if (size < 10 || std::memcmp(data, "\x93NUMPY", 6) != 0)
    throw InputError(source + ": not an NPY file (bad magic; expected \\x93NUMPY)");
  const unsigned major = u[6];
  std::size_t header_len, header_start;
  if (major == 1) {
    header_len = std::size_t(u[8]) | std::size_t(u[9]) << 8;
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (size < 12) throw InputError(source + ": NPY header is truncated");
    header_len = std::size_t(u[8]) | std::size_t(u[9]) << 8 | std::size_t(u[10]) << 16 | std::size_t(u[11]) << 24;
    header_start = 12;
  } else {
    throw InputError(source + ": unsupported NPY version " + std::to_string(major) + "." + std::to_string(u[7]) +
                     " (supported: 1.0, 2.0, 3.0)");
  }
  if (header_len > size - header_start) throw InputError(source + ": NPY header is truncated");
  std::string_view header(data + header_start, header_len);
  NpyHeader h = PyDictParser(header, source).parse();

  const std::string& d = h.descr;
  std::size_t item = 0;
  NpyKind kind = NpyKind::F;
  if (d.size() >= 3 && (d[0] == '<' || d[0] == '|')) {
    // '|' (no byte order) is for one-byte types only.
    char k = d[1];
    std::size_t n = 0;
    auto r = std::from_chars(d.data() + 2, d.data() + d.size(), n);
    bool whole = r.ec == std::errc() && r.ptr == d.data() + d.size();
    bool one_byte_prefix = d[0] != '<';
    if (whole) {
      if (k == 'f' && (n == 4 || n == 8) && !one_byte_prefix) kind = NpyKind::F, item = n;
      if (k == 'i' && (n == 1 || n == 2 || n == 4 || n == 8) && (!one_byte_prefix || n == 1)) kind = NpyKind::I, item = n;
      if (k == 'u' && (n == 1 || n == 2 || n == 4 || n == 8) && (!one_byte_prefix || n == 1)) kind = NpyKind::U, item = n;
      if (k == 'b' && n == 1) kind = NpyKind::B, item = 1;
    }
  }
  if (!item) {
    std::string why = !d.empty() && d[0] == '>' ? " (big-endian)" : "";
    throw InputError(source + ": unsupported NPY dtype '" + d + "'" + why +
                     "; supported: <f4, <f8, <i1, <i2, <i4, <i8, <u1, <u2, <u4, <u8, |i1, |u1, |b1");
  }

  std::size_t rows = 0, cols = 0;
  if (h.shape.size() == 1) {
    rows = h.shape[0];
    cols = 1;
  } else if (h.shape.size() == 2) {
    rows = h.shape[0];
    cols = h.shape[1];
  } else {
    throw InputError(source + ": NPY array has " + std::to_string(h.shape.size()) +
                     " dimensions; expected a 1-D or 2-D array (rows x columns)");
  }
  const std::size_t data_start = header_start + header_len;
  const std::size_t have = size - data_start;
  const std::size_t max = std::numeric_limits<std::size_t>::max();
  const bool overflow = (cols && rows > max / cols) || (rows * cols > max / item);
  if (overflow || rows * cols * item > have) {
    std::string need = overflow ? "more than " + std::to_string(max) : std::to_string(rows * cols * item);
    throw InputError(source + ": NPY data is truncated: shape (" + std::to_string(rows) + ", " + std::to_string(cols) +
                     ") of '" + d + "' needs " + need + " bytes, the file has " + std::to_string(have));
  }

  return {kind, item, rows, cols, h.fortran && h.shape.size() == 2, data_start};
}

Table npy_table(const char* data, const std::string& source, const NpyLayout& l, std::size_t begin, std::size_t end,
                const std::vector<double>& origins) {
  const auto* u = reinterpret_cast<const unsigned char*>(data);
  const NpyKind kind = l.kind;
  const std::size_t item = l.item, rows = l.rows, cols = l.cols;
  const bool f = l.fortran;
  Table t;
  t.source = source;
  t.rows = end - begin;
  t.columns.resize(cols);
  for (std::size_t c = 0; c < cols; ++c) {
    char name[24];   // (not "c" + std::to_string(c): GCC 12's -Wrestrict misfires on it here)
    std::snprintf(name, sizeof name, "c%zu", c);
    t.columns[c].name = name;
  }
  const unsigned char* p = u + l.data_start;
  switch (kind) {
    case NpyKind::F:
      if (item == 4)
        npy_convert<float>(p, rows, cols, f, t, begin, end, origins);
      else
        npy_convert<double>(p, rows, cols, f, t, begin, end, origins);
      break;
    case NpyKind::I:
      if (item == 1) npy_convert<std::int8_t>(p, rows, cols, f, t, begin, end, origins);
      if (item == 2) npy_convert<std::int16_t>(p, rows, cols, f, t, begin, end, origins);
      if (item == 4) npy_convert<std::int32_t>(p, rows, cols, f, t, begin, end, origins);
      if (item == 8) npy_convert<std::int64_t>(p, rows, cols, f, t, begin, end, origins);
      break;
    case NpyKind::U:
      if (item == 1) npy_convert<std::uint8_t>(p, rows, cols, f, t, begin, end, origins);
      if (item == 2) npy_convert<std::uint16_t>(p, rows, cols, f, t, begin, end, origins);
      if (item == 4) npy_convert<std::uint32_t>(p, rows, cols, f, t, begin, end, origins);
      if (item == 8) npy_convert<std::uint64_t>(p, rows, cols, f, t, begin, end, origins);
      break;
    case NpyKind::B:
      for (std::size_t c = 0; c < cols; ++c) {
        std::vector<float>& v = t.columns[c].values;
        v.resize(end - begin);
        for (std::size_t r = begin; r < end; ++r) v[r - begin] = p[f ? c * rows + r : r * cols + c] ? 1.0f : 0.0f;
        t.columns[c].seen.lo = 0;
        t.columns[c].seen.hi = 1;
      }
      break;
  }
  return t;
}
}  // namespace

Table parse_npy(const char* data, std::size_t size, const std::string& source) {
  const NpyLayout l = npy_layout(data, size, source);
  return npy_table(data, source, l, 0, l.rows, {});
}

std::size_t npy_rows(const char* data, std::size_t size, const std::string& source) {
  return npy_layout(data, size, source).rows;
}

Table parse_npy_part(const char* data, std::size_t size, const std::string& source, std::size_t begin,
                     std::size_t end, const PartAgreement& agreed) {
  const NpyLayout l = npy_layout(data, size, source);
  end = std::min(end, l.rows);
  begin = std::min(begin, end);
  return npy_table(data, source, l, begin, end, agreed.origins);
}

namespace {
enum class Kind { Csv, Gz, Npy, NpyGz };
Kind kind_of(const std::string& path) {
  if (ends_with_nocase(path, ".npy.gz")) return Kind::NpyGz;
  if (ends_with_nocase(path, ".gz")) return Kind::Gz;
  if (ends_with_nocase(path, ".csv")) return Kind::Csv;
  if (ends_with_nocase(path, ".npy")) return Kind::Npy;
  throw InputError("cannot load '" + path + "': unknown file extension; supported: .csv, .csv.gz (or .gz), .npy");
}

Table parse_kind(Kind kind, std::vector<char> bytes, const std::string& source, const LoadOptions& options) {
  if (kind == Kind::Gz || kind == Kind::NpyGz) bytes = gunzip(bytes, source);
  return (kind == Kind::Npy || kind == Kind::NpyGz) ? parse_npy(bytes.data(), bytes.size(), source)
                                                   : parse_csv(bytes.data(), bytes.size(), source, options);
}
}  // namespace

Table parse_table(const char* data, std::size_t size, const std::string& source, const LoadOptions& options) {
  const Kind kind = kind_of(source);
  return parse_kind(kind, std::vector<char>(data, data + size), source, options);
}

namespace {
// An NPY file read in blocks of rows from its mapping, the pages of each block given back once
// read: twice (each column's range, then its offsets from the origin that range chooses, as
// store_values does), straight into packed columns (pack_columns' layout). So a load holds the
// table about once, not the file's bytes beside it.
template <class T>
void npy_convert_blocks(const FileBytes& bytes, const NpyLayout& l, Table& t, float* base) {
  const std::size_t rows = l.rows, cols = l.cols, item = sizeof(T);
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data()) + l.data_start;
  constexpr std::size_t kBlock = std::size_t(1) << 16;
  // Rows [b, e) of every column: f(c, r, value); then the block's bytes go back.
  auto each_block = [&](const auto& f) {
    if (l.fortran) {
      for (std::size_t c = 0; c < cols; ++c)
        for (std::size_t b = 0; b < rows; b += kBlock) {
          const std::size_t e = std::min(rows, b + kBlock);
          for (std::size_t r = b; r < e; ++r) f(c, r, double(load_le<T>(p + (c * rows + r) * item)));
          bytes.release(l.data_start + (c * rows + b) * item, l.data_start + (c * rows + e) * item);
        }
      return;
    }
    for (std::size_t b = 0; b < rows; b += kBlock) {
      const std::size_t e = std::min(rows, b + kBlock);
      for (std::size_t r = b; r < e; ++r)
        for (std::size_t c = 0; c < cols; ++c) f(c, r, double(load_le<T>(p + (r * cols + c) * item)));
      bytes.release(l.data_start + b * cols * item, l.data_start + e * cols * item);
    }
  };
  std::vector<double> lo(cols, std::numeric_limits<double>::infinity()), hi(cols, -lo[0]);
  std::vector<char> float_exact(cols, 1), exact(cols, 1);
  each_block([&](std::size_t c, std::size_t, double v) {
    if (std::isfinite(v)) {
      lo[c] = std::min(lo[c], v);
      hi[c] = std::max(hi[c], v);
    }
    float_exact[c] &= (char)((double)(float)v == v || v != v);
  });
  for (std::size_t c = 0; c < cols; ++c) {
    Column& col = t.columns[c];
    col.seen.all_float32 = float_exact[c];
    col.seen.lo = lo[c];
    col.seen.hi = hi[c];
    col.origin = float_exact[c] || !(lo[c] <= hi[c]) ? 0.0 : choose_origin(lo[c], hi[c]);
  }
  each_block([&](std::size_t c, std::size_t r, double v) {
    const double d = v - t.columns[c].origin;
    const float f = (float)d;
    base[c * rows + r] = f;
    exact[c] &= (char)((double)f == d || d != d);
  });
  // The inexact columns' values as read (Column::doubles): a third pass, over those columns only.
  std::vector<std::vector<double>> keep(cols);
  bool any = false;
  for (std::size_t c = 0; c < cols; ++c) {
    t.columns[c].exact = exact[c];
    if (!exact[c]) keep[c].resize(rows), any = true;
  }
  if (any)
    each_block([&](std::size_t c, std::size_t r, double v) {
      if (!exact[c]) keep[c][r] = v;
    });
  for (std::size_t c = 0; c < cols; ++c)
    if (!exact[c]) t.columns[c].doubles = DoubleValues::owning(std::move(keep[c]));
}

Table load_npy(const std::string& path) {
  const FileBytes bytes(path);
  const NpyLayout l = npy_layout(bytes.data(), bytes.size(), path);
  if (l.kind == NpyKind::B) return parse_npy(bytes.data(), bytes.size(), path);
  Table t;
  t.source = path;
  t.rows = l.rows;
  t.columns.resize(l.cols);
  std::shared_ptr<void> keep = large_alloc(l.rows * l.cols * sizeof(float));
  float* base = static_cast<float*>(keep.get());
  for (std::size_t c = 0; c < l.cols; ++c) {
    char name[24];
    std::snprintf(name, sizeof name, "c%zu", c);
    Column& col = t.columns[c];
    col.name = name;
    col.external = base + c * l.rows;
    col.external_rows = l.rows;
    col.keep = keep;
  }
  switch (l.kind) {
    case NpyKind::F:
      if (l.item == 4) npy_convert_blocks<float>(bytes, l, t, base);
      else npy_convert_blocks<double>(bytes, l, t, base);
      break;
    case NpyKind::I:
      if (l.item == 1) npy_convert_blocks<std::int8_t>(bytes, l, t, base);
      if (l.item == 2) npy_convert_blocks<std::int16_t>(bytes, l, t, base);
      if (l.item == 4) npy_convert_blocks<std::int32_t>(bytes, l, t, base);
      if (l.item == 8) npy_convert_blocks<std::int64_t>(bytes, l, t, base);
      break;
    case NpyKind::U:
      if (l.item == 1) npy_convert_blocks<std::uint8_t>(bytes, l, t, base);
      if (l.item == 2) npy_convert_blocks<std::uint16_t>(bytes, l, t, base);
      if (l.item == 4) npy_convert_blocks<std::uint32_t>(bytes, l, t, base);
      if (l.item == 8) npy_convert_blocks<std::uint64_t>(bytes, l, t, base);
      break;
    case NpyKind::B:
      break;
  }
  return t;
}
}  // namespace

Table load_table(const std::string& path, const LoadOptions& options) {
  const Kind kind = kind_of(path);   // before reading: an unknown extension reads nothing
  if (kind == Kind::Npy) return load_npy(path);
  return parse_kind(kind, read_file(path), path, options);
}

void FileBytes::release(std::size_t begin, std::size_t end) const {
  if (!map_) return;
  const std::size_t page = (std::size_t)::sysconf(_SC_PAGESIZE);
  const std::size_t b = (begin + page - 1) / page * page, e = std::min(end, size_) / page * page;
  if (e > b) ::madvise(static_cast<char*>(map_) + b, e - b, MADV_DONTNEED);
}

FileBytes::FileBytes(const std::string& path) {
  const Kind kind = kind_of(path);
  npy_ = kind == Kind::Npy || kind == Kind::NpyGz;
  if (kind == Kind::Gz || kind == Kind::NpyGz) {
    owned_ = gunzip(read_file(path), path);
    data_ = owned_.data();
    size_ = owned_.size();
    return;
  }
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    throw InputError("cannot open '" + path + "': " + std::strerror(err));
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    // Not a regular file (a pipe, a folder): read as load_table reads it, or fail as it fails.
    owned_ = read_file(path);
    data_ = owned_.data();
    size_ = owned_.size();
    return;
  }
  size_ = std::size_t(st.st_size);
  if (size_ > 0) {
    map_ = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (map_ == MAP_FAILED) {
      const int err = errno;
      ::close(fd);
      map_ = nullptr;
      throw InputError("cannot map '" + path + "': " + std::strerror(err));
    }
    data_ = static_cast<const char*>(map_);
  }
  ::close(fd);
}

FileBytes::~FileBytes() {
  if (map_) ::munmap(map_, size_);
}

}  // namespace amortile

namespace amortile {

void pack_columns(Table& table) {
  const std::size_t rows = table.rows, ncols = table.columns.size();
  if (ncols == 0) return;
  for (const Column& c : table.columns)
    if (c.size() != rows) throw std::logic_error("pack_columns: a column of another length");
  constexpr std::size_t kAlign = 4096;
  const float* at = table.columns[0].data();
  bool packed = reinterpret_cast<std::uintptr_t>(at) % kAlign == 0;
  for (std::size_t c = 0; packed && c < ncols; ++c) packed = table.columns[c].data() == at + c * rows;
  if (packed) return;   // (load_table of an NPY packs as it reads)
  std::shared_ptr<void> keep = large_alloc(rows * ncols * sizeof(float));
  float* base = static_cast<float*>(keep.get());
  for (std::size_t c = 0; c < ncols; ++c) {
    Column& col = table.columns[c];
    std::copy(col.data(), col.data() + rows, base + c * rows);
    std::vector<float>().swap(col.values);   // freed column by column: the table is held about once
    col.external = base + c * rows;
    col.external_rows = rows;
    col.keep = keep;
  }
}

}  // namespace amortile
