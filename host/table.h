#pragma once
// A table of float32 columns loaded from CSV, CSV.gz or NPY. NaN marks a missing value.
// String columns become integer codes (stored as floats 0, 1, 2, ...) into a sorted dictionary.
#include <cstddef>
#include <string>
#include <vector>

namespace amortile {

struct Column {
  std::string name;
  std::vector<float> values;              // one per row; NaN = missing
  std::vector<std::string> categories;    // non-empty for a string column: code k names categories[k]
  bool categorical() const { return !categories.empty(); }
};

enum class BadRows { Error, Skip };

struct LoadOptions {
  BadRows bad_rows = BadRows::Error;
};

struct Table {
  std::vector<Column> columns;
  std::size_t rows = 0;
  std::size_t skipped_rows = 0;   // rows dropped under BadRows::Skip
  std::string source;             // the path it was loaded from

  // Index of the named column; throws InputError naming the column, the file and the columns it has.
  std::size_t column_index(const std::string& name) const;
  const Column& column(const std::string& name) const { return columns[column_index(name)]; }
};

// Loads by extension: .csv, .csv.gz (also .gz), .npy. Throws InputError naming file, line and column.
Table load_table(const std::string& path, const LoadOptions& options = {});

// The parsers, on bytes already in memory (`source` names them in messages).
Table parse_csv(const char* data, std::size_t size, const std::string& source, const LoadOptions& options = {});
Table parse_npy(const char* data, std::size_t size, const std::string& source);
// Bytes of a file named `source`, read by its extension as load_table reads the file.
Table parse_table(const char* data, std::size_t size, const std::string& source, const LoadOptions& options = {});

}  // namespace amortile
