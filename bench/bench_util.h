#pragma once
// Small helpers shared by the benchmarks.
#include <sstream>
#include <string>
#include <utility>
#include <vector>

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

}  // namespace amortile::bench
