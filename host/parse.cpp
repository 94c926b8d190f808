#include "host/parse.h"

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

}  // namespace amortile
