#pragma once
// A table of numeric columns loaded from CSV, CSV.gz or NPY, read in double and kept as float32
// offsets from a per-column origin (double), so that a column's resolution follows its spread, not
// its magnitude (Unix timestamps of one day keep whole seconds and better). NaN marks a missing
// value. String columns become integer codes (stored as floats 0, 1, 2, ...) into a sorted dictionary.
// CSV columns of ISO 8601 dates and date-times become time columns: seconds since the Unix epoch.
#include <cstddef>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace amortile {

// What a read saw of one column, in double, before the float32 offsets: what parts of one table read
// apart (MPI ranks, each with its share of the file) agree on to store their values as one read of
// the whole file would (the same column types, origins and so the same offsets).
struct ColumnSeen {
  bool text = false;          // read as a string column
  bool numbers = false;       // a number was read (CSV)
  bool times = false;         // a date was read (CSV)
  bool all_float32 = true;    // every value read is a float32 as it is (then the origin is 0)
  double lo = std::numeric_limits<double>::infinity();   // the finite values' min and max
  double hi = -std::numeric_limits<double>::infinity();
  bool infinite = false;      // an infinite value was read (set_values)
};

// Doubles n values `stride` elements apart, kept alive by `keep` (a vector of them, or a caller's array).
struct DoubleValues {
  const double* data = nullptr;
  std::size_t n = 0;
  std::ptrdiff_t stride = 1;
  std::shared_ptr<const void> keep{};
  explicit operator bool() const { return data != nullptr; }
  double operator[](std::size_t r) const { return data[(std::ptrdiff_t)r * stride]; }
  static DoubleValues owning(std::vector<double> v) {
    auto p = std::make_shared<const std::vector<double>>(std::move(v));
    return {p->data(), p->size(), 1, p};
  }
};

struct Column {
  std::string name;
  std::vector<float> values;              // one per row, an offset from `origin`; NaN = missing
  std::vector<std::string> categories;    // non-empty for a string column: code k names categories[k]
  // Row r's value is origin + values[r]. The origin is 0 when every value is a float32 as it is, and
  // choose_origin of the column's range otherwise; `exact` says whether every value read is origin + values[r] exactly
  // (integers whose spread is under 2^24, float32 sources, times in whole seconds over months, ...);
  // otherwise values[r] is the nearest float32 to the offset, 2^-24 of the spread or finer.
  double origin = 0.0;
  bool exact = true;
  // A time column: a CSV column of ISO 8601 dates or date-times (parse_time), its values seconds
  // since 1970-01-01T00:00:00Z (UTC, leap seconds not counted, as Unix time); never categorical.
  bool time = false;
  // Values held elsewhere (a caller's float32 array, origin 0): `external` points at them and `keep`
  // keeps them alive; `values` is then empty. data() is the values either way.
  const float* external = nullptr;
  std::size_t external_rows = 0;
  std::shared_ptr<const void> keep{};
  ColumnSeen seen{};   // set by the file readers
  // The values as read, in double, kept where the offsets are inexact (`exact` false; empty
  // otherwise, and where a reader could not keep them): a view whose cells are finer than the
  // offsets resolve re-derives offsets from an origin near it from these (raster/layout.h
  // view_column), so that it stays exact at any zoom. 8 bytes a row on top of the offsets.
  DoubleValues doubles{};
  const float* data() const { return external ? external : values.data(); }
  std::size_t size() const { return external ? external_rows : values.size(); }
  bool categorical() const { return !categories.empty(); }
  double value(std::size_t r) const { return origin + (double)data()[r]; }
  // Row r's value as read: doubles when kept, else value(r).
  double read_value(std::size_t r) const { return doubles ? doubles[r] : value(r); }
};

enum class BadRows { Error, Skip };

struct LoadOptions {
  BadRows bad_rows = BadRows::Error;
  // CSV fields that are missing values besides pandas' default spellings ("", "NA", "NaN", "null",
  // "N/A", "#N/A", "None", ...; see host/table.cpp): compared with the field's whole text (after the
  // quotes and the blanks around it are dropped), case-sensitively, in every column.
  std::vector<std::string> na_values;
  // The CSV field delimiter (--delimiter); 0: a comma, and a header that is one unquoted field
  // holding ';', a tab or '|' is an error that says which delimiter to give. Spaces and tabs around
  // fields are dropped, but for the delimiter itself.
  char delimiter = 0;
};

struct Table {
  std::vector<Column> columns;
  std::size_t rows = 0;
  std::size_t skipped_rows = 0;   // rows dropped under BadRows::Skip
  std::string source;             // the path it was loaded from
  // What the reader noticed but did not treat as an error, one sentence each, naming the file (a
  // column of numbers but for a few strings, read as a string column: which, and how to read them
  // as missing instead). Front ends show them.
  std::vector<std::string> warnings;

  // Index of the named column; throws InputError naming the column, the file and the columns it has.
  std::size_t column_index(const std::string& name) const;
  const Column& column(const std::string& name) const { return columns[column_index(name)]; }
};

// The origin for values in [lo, hi] (finite, lo <= hi): 0 when the column reaches within 4 spreads
// of 0 (offsets lose at most 2 bits against the values themselves), else the midpoint rounded to a
// multiple of a power of two at most a quarter of the spread (so whole numbers stay whole, and
// value - origin is exact in double).
double choose_origin(double lo, double hi);
// What one pass over n contiguous values sees (scan_values): the min and max of the finite values
// (infinite: one is infinite), and whether one is not a float32 as it is.
struct ValueScan {
  double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
  bool infinite = false, inexact = false;
};
// That pass, writing each value as float32 to `out` where out is not null.
ValueScan scan_values(const double* values, std::size_t n, float* out);
ValueScan scan_values(const float* values, std::size_t n, float* out);

// Sets the column's origin, values and exact flag from values in double (NaN = missing).
void set_values(Column& column, const std::vector<double>& values);
// The same from n doubles `stride` elements apart (no copy of them is made). `origin`, when given
// (not NaN), is used instead of the one the values would choose: shards of one column (MPI ranks,
// Dask partitions) take the whole column's, so that every value gets the offset it gets in one table.
// keep_doubles false: no copy in Column::doubles (a caller that keeps the values sets it to them).
// dst: n floats of the caller's to hold the offsets (a packed table's column); the column is then
// `external` to them (the caller sets keep).
void set_values(Column& column, const double* values, std::size_t n, std::ptrdiff_t stride = 1,
                double origin = std::numeric_limits<double>::quiet_NaN(),
                bool keep_doubles = true, float* dst = nullptr);

// An ISO 8601 date or date-time in seconds since the Unix epoch (proleptic Gregorian calendar):
// YYYY-MM-DD, optionally followed by 'T' or a space and hh:mm or hh:mm:ss, optionally with a
// fraction of a second (.f, any number of digits) and then 'Z' or an offset +hh:mm / -hh:mm (no
// offset: UTC). Years 0000-9999, months, days (leap years too), hours 00-23, minutes and seconds
// 00-59 are checked. The whole text must match (no blanks); returns false otherwise.
bool parse_time(std::string_view text, double& seconds);
// Seconds since the Unix epoch as ISO 8601 text that parse_time reads back: YYYY-MM-DD at a
// midnight, else YYYY-MM-DDThh:mm:ssZ with the fraction of a second to the microsecond (trailing
// zeros dropped). Outside years 0000-9999 (or not finite): the number, as %.17g writes it.
std::string format_time(double seconds);

// Moves every column's values into one allocation (host/large_array.h), column c at offset c * rows
// (floats), aligned to 4096 bytes at least: the layout of a table chunk on the device (raster/raster_pass.h), so that a device
// that shares the host's memory reads the columns in place. Columns become `external` to it.
void pack_columns(Table& table);

// Loads by extension: .csv, .csv.gz (also .gz), .npy. Throws InputError naming file, line and column.
Table load_table(const std::string& path, const LoadOptions& options = {});

// The parsers, on bytes already in memory (`source` names them in messages).
Table parse_csv(const char* data, std::size_t size, const std::string& source, const LoadOptions& options = {});
Table parse_npy(const char* data, std::size_t size, const std::string& source);
// Bytes of a file named `source`, read by its extension as load_table reads the file.
Table parse_table(const char* data, std::size_t size, const std::string& source, const LoadOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Parts of one file read apart (an MPI rank's share), each a Table of its rows, that together are
// the table load_table reads: the same rows, and once the parts have agreed on what they saw
// (Column::seen: a column is text when any part read text, or numbers in one and dates in another;
// its origin is the one the whole column's range chooses), the same float32 values and category
// codes. Cutting and agreeing is the caller's (frontends/mpi.cpp); these read.

// What the parts agreed on (each empty: as the part reads it).
struct PartAgreement {
  std::vector<char> text;         // per column: read it as a string column
  std::vector<double> origins;    // per column: the origin (NaN: the part's own choice)
};

// A file's bytes, mapped (.csv, .npy: only the pages read are loaded) or decompressed whole into
// memory (.gz: a gzip stream cannot be entered in the middle, so every part decompresses all of it).
class FileBytes {
 public:
  explicit FileBytes(const std::string& path);   // throws InputError
  ~FileBytes();
  FileBytes(const FileBytes&) = delete;
  FileBytes& operator=(const FileBytes&) = delete;
  const char* data() const { return data_; }
  std::size_t size() const { return size_; }
  bool npy() const { return npy_; }
  // Gives back the resident pages of bytes [begin, end) once read (a mapped file: they are read
  // from the file again if touched); nothing for bytes held in memory.
  void release(std::size_t begin, std::size_t end) const;

 private:
  const char* data_ = nullptr;
  std::size_t size_ = 0;
  void* map_ = nullptr;
  std::vector<char> owned_;
  bool npy_ = false;
};

// A CSV's header: the byte its body starts at and that byte's line (1-based). Throws as
// parse_csv does for a bad header.
struct CsvHeader {
  std::size_t body = 0;
  std::size_t body_line = 1;
  std::size_t columns = 0;
};
CsvHeader read_csv_header(const char* data, std::size_t size, const std::string& source,
                          const LoadOptions& options = {});
// The first record start at or after byte `pos` (>= the body's start): `pos` itself when it follows
// a line feed outside quotes, else the byte after the next line feed outside quotes (size when there
// is none). `in_quotes`: whether `pos` is inside a quoted field, i.e. an odd number of quotes lies
// between the body's start and `pos` (exact for RFC 4180 files, whose quotes all open, close or
// escape; parse_csv_part detects the others).
std::size_t csv_record_start(const char* data, std::size_t size, std::size_t pos, bool in_quotes);
// The records in bytes [begin, end) of the CSV (begin and end record starts or the end of the file),
// `first_line` being the line of `begin`: a Table as parse_csv reads, with the header's columns.
// Throws InputError, and for a quote inside an unquoted field (with which quote counts do not tell
// where records start) an error that says to run the file in one part.
Table parse_csv_part(const char* data, std::size_t size, const std::string& source, const LoadOptions& options,
                     std::size_t begin, std::size_t end, std::size_t first_line, const PartAgreement& agreed = {});
// The rows of an NPY file, and rows [begin, end) of it as a Table (names c0, c1, ...).
std::size_t npy_rows(const char* data, std::size_t size, const std::string& source);
Table parse_npy_part(const char* data, std::size_t size, const std::string& source, std::size_t begin,
                     std::size_t end, const PartAgreement& agreed = {});
// Recodes a string column read in part to the codes of `all`, the sorted categories of every part
// (a superset of the column's own).
void recode_categories(Column& column, const std::vector<std::string>& all);

}  // namespace amortile
