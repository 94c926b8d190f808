#pragma once
// A synthetic table of any size, the same bits on every machine: integer hashing (SplitMix64) and
// sums of uniforms (no libm), four columns of clustered, correlated values.
#include <cstdint>
#include <string>

#include "host/table.h"

namespace amortile::bench {

inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Uniform in [0, 1) from 24 bits: exact in float.
inline float unit(std::uint64_t h) { return (float)(h >> 40) * (1.0f / 16777216.0f); }

// rows x {c0, c1, c2, c3}: 8 clusters; within a cluster each column is its centre plus an
// Irwin-Hall(4) offset, c1 and c2 leaning on c0 so that PCP lines bundle and cross.
inline Table synthetic_table(std::size_t rows, std::uint64_t seed = 1) {
  Table t;
  t.rows = rows;
  t.source = "synthetic-" + std::to_string(rows);
  t.columns.resize(4);
  for (int c = 0; c < 4; ++c) {
    t.columns[c].name = "c" + std::to_string(c);
    t.columns[c].values.resize(rows);
  }
  for (std::size_t r = 0; r < rows; ++r) {
    const std::uint64_t h0 = splitmix64(seed * 0x100000001b3ull + r);
    const int k = (int)(h0 & 7);
    float off[4];
    for (int c = 0; c < 4; ++c) {
      const std::uint64_t h = splitmix64(h0 + (std::uint64_t)c + 1);
      off[c] = unit(h) + unit(h << 16) + unit(h << 32) + unit(splitmix64(h)) - 2.0f;   // -2..2
    }
    const float centre = (float)k;
    t.columns[0].values[r] = centre + 0.6f * off[0];
    t.columns[1].values[r] = 0.5f * t.columns[0].values[r] + (float)((k * 3) % 8) + 0.8f * off[1];
    t.columns[2].values[r] = -t.columns[0].values[r] + 1.2f * off[2];
    t.columns[3].values[r] = (float)((k * 5) % 8) + 1.5f * off[3] * off[3];
  }
  return t;
}

}  // namespace amortile::bench
