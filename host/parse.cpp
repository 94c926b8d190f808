#include "host/parse.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <limits>

#include "host/error.h"

namespace amortile {

std::size_t parse_bytes(const std::string& what, const std::string& text) {
  std::string digits = text;
  unsigned shift = 0;
  if (!digits.empty()) {
    const char u = (char)std::toupper((unsigned char)digits.back());
    if (u == 'K' || u == 'M' || u == 'G') {
      shift = u == 'K' ? 10 : u == 'M' ? 20 : 30;
      digits.pop_back();
    }
  }
  unsigned long long v = 0;
  auto res = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  if (digits.empty() || res.ec != std::errc() || res.ptr != digits.data() + digits.size())
    throw InputError(what + " '" + text + "' is not a byte count such as 65536, 64K, 512M or 2G");
  if (v > (std::numeric_limits<std::size_t>::max() >> 31 >> shift)) throw InputError(what + " " + text + " is too large");
  return (std::size_t)v << shift;
}

std::string format_bytes(std::size_t bytes) {
  if (bytes < 1024) return std::to_string(bytes) + " B";
  const char* units[] = {"KiB", "MiB", "GiB", "TiB"};
  double v = (double)bytes / 1024;
  int u = 0;
  while (v >= 1024 && u < 3) {
    v /= 1024;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %s", v, units[u]);
  return buf;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  auto lower = [](char c) { return (char)std::tolower((unsigned char)c); };
  const std::size_t n = a.size(), m = b.size();
  // Three rows of the dynamic programme: i - 2, i - 1 and i.
  std::vector<std::size_t> two(m + 1), one(m + 1), cur(m + 1);
  for (std::size_t j = 0; j <= m; ++j) one[j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= m; ++j) {
      const bool same = lower(a[i - 1]) == lower(b[j - 1]);
      cur[j] = std::min({one[j] + 1, cur[j - 1] + 1, one[j - 1] + (same ? 0 : 1)});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) && lower(a[i - 2]) == lower(b[j - 1]))
        cur[j] = std::min(cur[j], two[j - 2] + 1);
    }
    std::swap(two, one);
    std::swap(one, cur);
  }
  return one[m];
}

std::vector<std::string> close_names(const std::string& name, const std::vector<std::string>& known) {
  const std::size_t limit = std::max<std::size_t>(1, name.size() / 3);
  std::size_t best = limit + 1;
  std::vector<std::string> out;
  for (const std::string& k : known) {
    const std::size_t d = edit_distance(name, k);
    if (d > limit || d > best || d >= name.size()) continue;   // a name rewritten whole is no near miss
    if (d < best) out.clear();
    best = d;
    if (out.size() < 3) out.push_back(k);
  }
  return out;
}

std::string did_you_mean(const std::string& name, const std::vector<std::string>& known, const std::string& prefix) {
  const std::vector<std::string> close = close_names(name, known);
  if (close.empty()) return "";
  std::string s = " (did you mean ";
  for (std::size_t i = 0; i < close.size(); ++i)
    s += (i == 0 ? "" : i + 1 == close.size() ? " or " : ", ") + ("'" + prefix + close[i] + "'");
  return s + "?)";
}

}  // namespace amortile
