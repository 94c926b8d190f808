#include "host/parts.h"

#include <glob.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "host/error.h"

namespace amortile {

namespace {
constexpr std::size_t kMaxCategories = std::size_t(1) << 24;   // codes stay exact in float32

std::string names_of(const Table& t) {
  std::string s;
  for (const Column& c : t.columns) s += (s.empty() ? "" : ",") + c.name;
  return s;
}
}  // namespace

std::vector<std::string> data_files(const std::string& data) {
  struct stat st {};
  if (data.find_first_of("*?[") == std::string::npos || ::stat(data.c_str(), &st) == 0) return {data};
  glob_t g{};
  const int rc = ::glob(data.c_str(), 0, nullptr, &g);
  std::vector<std::string> files;
  if (rc == 0)
    for (std::size_t k = 0; k < g.gl_pathc; ++k) files.emplace_back(g.gl_pathv[k]);
  ::globfree(&g);
  if (rc == GLOB_NOMATCH || (rc == 0 && files.empty()))
    throw InputError("--data '" + data + "' matches no file (a pattern: *, ? and [...] as the shell reads them)");
  if (rc != 0) throw InputError("--data '" + data + "': cannot list the files of the pattern");
  std::sort(files.begin(), files.end());   // glob sorts by the locale's collation; this is bytewise
  return files;
}

Part whole_file(const std::string& path, const LoadOptions& options, bool empty) {
  Part p;
  p.path = path;
  p.bytes = std::make_shared<FileBytes>(path);
  if (p.bytes->npy()) {
    p.begin = 0;
    p.end = empty ? 0 : npy_rows(p.bytes->data(), p.bytes->size(), path);
  } else {
    const CsvHeader h = read_csv_header(p.bytes->data(), p.bytes->size(), path, options);
    p.begin = h.body;
    p.end = empty ? h.body : p.bytes->size();
    p.first_line = h.body_line;
  }
  return p;
}

void read_part(Part& p, const LoadOptions& options, const PartAgreement& agreed) {
  const FileBytes& b = *p.bytes;
  p.table = b.npy() ? parse_npy_part(b.data(), b.size(), p.path, p.begin, p.end, agreed)
                    : parse_csv_part(b.data(), b.size(), p.path, options, p.begin, p.end, p.first_line, agreed);
}

void check_same_columns(const Part& part, const Part& reference) {
  const std::string mine = names_of(part.table), theirs = names_of(reference.table);
  if (mine != theirs)
    throw InputError("'" + part.path + "' has the columns " + mine + " but '" + reference.path + "' has " + theirs +
                     ": the files of one table must have the same columns, in the same order");
}

std::vector<ColumnSeen> seen_of(const Table& table) {
  std::vector<ColumnSeen> s;
  for (const Column& c : table.columns) s.push_back(c.seen);
  return s;
}

void merge_seen(std::vector<ColumnSeen>& into, const std::vector<ColumnSeen>& part) {
  if (into.empty()) {
    into = part;
    return;
  }
  if (into.size() != part.size()) throw std::logic_error("merge_seen: parts of other tables");
  for (std::size_t c = 0; c < into.size(); ++c) {
    ColumnSeen& a = into[c];
    const ColumnSeen& b = part[c];
    a.text |= b.text;
    a.numbers |= b.numbers;
    a.times |= b.times;
    a.all_float32 &= b.all_float32;
    a.lo = std::min(a.lo, b.lo);
    a.hi = std::max(a.hi, b.hi);
  }
}

PartAgreement agreement_of(const std::vector<ColumnSeen>& whole) {
  PartAgreement a;
  a.text.assign(whole.size(), 0);
  a.origins.assign(whole.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t c = 0; c < whole.size(); ++c) {
    const ColumnSeen& s = whole[c];
    a.text[c] = s.text || (s.numbers && s.times);   // as one reader would decide
    if (!a.text[c]) a.origins[c] = !s.all_float32 && s.lo <= s.hi ? choose_origin(s.lo, s.hi) : 0.0;
  }
  return a;
}

bool reads_otherwise(const Table& part, const PartAgreement& agreed) {
  for (std::size_t c = 0; c < part.columns.size(); ++c) {
    const Column& col = part.columns[c];
    if ((agreed.text[c] != 0) != col.seen.text || (!agreed.text[c] && agreed.origins[c] != col.origin)) return true;
  }
  return false;
}

std::vector<std::vector<std::string>> categories_of(const Table& part, const PartAgreement& agreed) {
  std::vector<std::vector<std::string>> cats(part.columns.size());
  for (std::size_t c = 0; c < part.columns.size(); ++c)
    if (agreed.text[c]) cats[c] = part.columns[c].categories;   // sorted by the reader
  return cats;
}

void merge_categories(std::vector<std::vector<std::string>>& into, const std::vector<std::vector<std::string>>& part) {
  if (into.empty()) {
    into = part;
    return;
  }
  for (std::size_t c = 0; c < into.size(); ++c) {
    std::vector<std::string> u;
    u.reserve(into[c].size() + part[c].size());
    std::set_union(into[c].begin(), into[c].end(), part[c].begin(), part[c].end(), std::back_inserter(u));
    into[c] = std::move(u);
  }
}

void recode_part(Table& part, const std::vector<std::vector<std::string>>& whole, const PartAgreement& agreed,
                 const std::string& source) {
  for (std::size_t c = 0; c < part.columns.size(); ++c) {
    if (!agreed.text[c]) continue;
    if (whole[c].size() > kMaxCategories)
      throw InputError(source + ": column '" + part.columns[c].name + "' has more than " +
                       std::to_string(kMaxCategories) + " distinct strings; their codes would not be exact as float32");
    recode_categories(part.columns[c], whole[c]);
  }
}

void settle_flags(Table& part, const std::vector<char>& all_exact, const std::vector<char>& any_times,
                  const PartAgreement& agreed) {
  for (std::size_t c = 0; c < part.columns.size(); ++c) {
    part.columns[c].exact = all_exact[c] != 0;
    part.columns[c].time = !agreed.text[c] && any_times[c];
  }
}

Table concatenate(std::vector<Table>&& parts, const std::string& source) {
  if (parts.empty()) throw std::logic_error("concatenate: no parts");
  Table out = std::move(parts[0]);
  out.source = source;
  std::size_t rows = out.rows;
  for (std::size_t k = 1; k < parts.size(); ++k) rows += parts[k].rows;
  for (std::size_t c = 0; c < out.columns.size(); ++c) {
    Column& col = out.columns[c];
    col.values.reserve(rows);
    for (std::size_t k = 1; k < parts.size(); ++k) {
      const Column& more = parts[k].columns[c];
      if (more.origin != col.origin && more.size() > 0 && col.size() > 0)
        throw std::logic_error("concatenate: parts of other origins in column " + col.name + ": " + std::to_string(col.origin) + " and " + std::to_string(more.origin));
      col.values.insert(col.values.end(), more.data(), more.data() + more.size());
    }
  }
  for (std::size_t k = 1; k < parts.size(); ++k) {
    out.skipped_rows += parts[k].skipped_rows;
    out.warnings.insert(out.warnings.end(), parts[k].warnings.begin(), parts[k].warnings.end());
  }
  out.rows = rows;
  if (parts.size() > 1) {
    std::vector<ColumnSeen> seen;
    for (const Table& t : parts) merge_seen(seen, seen_of(t));
    for (std::size_t c = 0; c < out.columns.size(); ++c) out.columns[c].seen = seen[c];
  }
  return out;
}

Table load_files(const std::vector<std::string>& paths, const std::string& source, const LoadOptions& options) {
  if (paths.size() == 1) return load_table(paths[0], options);
  std::vector<Part> parts;
  std::vector<ColumnSeen> seen;
  for (const std::string& p : paths) {
    parts.push_back(whole_file(p, options));
    read_part(parts.back(), options);
    check_same_columns(parts.back(), parts.front());
    merge_seen(seen, seen_of(parts.back().table));
  }
  const PartAgreement agreed = agreement_of(seen);
  std::vector<std::vector<std::string>> cats;
  const std::size_t ncols = seen.size();
  std::vector<char> exact(ncols, 1), times(ncols, 0);
  for (Part& p : parts) {
    // A part whose first rows read as one type and its whole as another would not equal one read
    // of all the files: read it again as the whole table reads.
    if (reads_otherwise(p.table, agreed)) read_part(p, options, agreed);
    merge_categories(cats, categories_of(p.table, agreed));
  }
  std::vector<Table> tables;
  for (Part& p : parts) {
    recode_part(p.table, cats, agreed, source);
    for (std::size_t c = 0; c < ncols; ++c) {
      exact[c] &= (char)p.table.columns[c].exact;
      times[c] |= (char)p.table.columns[c].seen.times;
    }
    tables.push_back(std::move(p.table));
    p.bytes.reset();
  }
  for (Table& t : tables) settle_flags(t, exact, times, agreed);
  return concatenate(std::move(tables), source);
}

Table load_data(const std::string& data, const LoadOptions& options) {
  return load_files(data_files(data), data, options);
}

}  // namespace amortile
