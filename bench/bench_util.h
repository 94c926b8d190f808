#pragma once
// Small helpers shared by the benchmarks.
#include <algorithm>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "raster/layout.h"

namespace amortile::bench {

inline std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string x;
  while (std::getline(ss, x, ',')) out.push_back(x);
  return out;
}

// "1920x1080" -> {1920, 1080}
inline std::pair<int, int> size_of(const std::string& s) {
  return {std::stoi(s.substr(0, s.find('x'))), std::stoi(s.substr(s.find('x') + 1))};
}

// `--key value` pairs into the named string options; false (with a message) on an unknown key.
inline bool parse_options(int argc, char** argv, const std::map<std::string, std::string*>& options) {
  if ((argc - 1) % 2 != 0) {   // a lone option (--help, a missing value) must not start a long run
    std::cerr << "options come as --name value pairs; known:";
    for (auto& [name, value] : options) std::cerr << " " << name;
    std::cerr << "\n";
    return false;
  }
  for (int i = 1; i + 1 < argc; i += 2) {
    auto it = options.find(argv[i]);
    if (it == options.end()) {
      std::cerr << "unknown option " << argv[i] << "\n";
      return false;
    }
    *it->second = argv[i + 1];
  }
  return true;
}

// The benchmarks' scene: flights-3m's day, hour, delay, distance at W x H, no margin.
inline PlotSpec flights_spec(PlotKind kind, int width, int height) {
  PlotSpec spec;
  spec.kind = kind;
  // A scatter of the two columns the README's scatter draws; the others over all four.
  spec.columns = kind == PlotKind::Scatter ? std::vector<std::string>{"distance", "delay"}
                                           : std::vector<std::string>{"day", "hour", "delay", "distance"};
  spec.width = width;
  spec.height = height;
  spec.margin = 0;
  return spec;
}

inline double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace amortile::bench
