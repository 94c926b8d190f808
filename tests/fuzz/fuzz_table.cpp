// libFuzzer harness for the table readers: the bytes are a file named FUZZ_SOURCE (".csv",
// ".csv.gz", ".npy"), read as load_table reads it. Bad input must end in an InputError; anything
// else (a crash, a sanitizer report, another exception, a broken invariant) is a finding.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <set>

#include "host/error.h"
#include "host/table.h"

using namespace amortile;

namespace {
void require(bool ok) {
  if (!ok) std::abort();
}

// What every loaded table promises: one value per row in every column, unique names, and codes of
// string columns that index their sorted, distinct categories.
void check(const Table& t) {
  std::set<std::string> names;
  for (const Column& c : t.columns) {
    require(c.values.size() == t.rows);
    require(names.insert(c.name).second);
    for (std::size_t i = 1; i < c.categories.size(); ++i) require(c.categories[i - 1] < c.categories[i]);
    if (!c.categorical()) continue;
    for (float v : c.values)
      require(std::isnan(v) || (v >= 0 && v == std::floor(v) && v < (float)c.categories.size()));
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const char* bytes = reinterpret_cast<const char*>(data);
  LoadOptions strict, lenient;
  lenient.bad_rows = BadRows::Skip;
  bool strict_ok = false;
  Table a;
  try {
    a = parse_table(bytes, size, FUZZ_SOURCE, strict);
    check(a);
    strict_ok = true;
  } catch (const InputError&) {
  }
  try {
    Table b = parse_table(bytes, size, FUZZ_SOURCE, lenient);
    check(b);
    // Where the strict reading succeeds, skipping bad rows skips none and reads the same table.
    if (strict_ok) {
      require(b.skipped_rows == 0 && b.rows == a.rows && b.columns.size() == a.columns.size());
      for (std::size_t c = 0; c < a.columns.size(); ++c) {
        require(a.columns[c].name == b.columns[c].name && a.columns[c].categories == b.columns[c].categories);
        for (std::size_t r = 0; r < a.rows; ++r) {
          const float x = a.columns[c].values[r], y = b.columns[c].values[r];
          require(x == y || (std::isnan(x) && std::isnan(y)));
        }
      }
    }
  } catch (const InputError&) {
    require(!strict_ok);   // lenient never fails where strict succeeds
  }
  return 0;
}
