#pragma once
// One table from several parts read apart: the files of a --data pattern (parts/*.csv), an MPI
// rank's share of a file or of the files, and what the parts agree on so that together they are the
// table one read of all their rows, in order, gives: the same column types, origins, float32 offsets,
// category codes, exactness and time flags (host/table.h, PartAgreement). The agreement is a merge
// of what each part saw (Column::seen) and of its categories; a process merges its own parts here,
// MPI ranks merge theirs with reductions (frontends/mpi.cpp) and then call the same functions.
#include <cstddef>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "host/table.h"

namespace amortile {

// The files --data names: the path itself when it names a file (or has no pattern characters), else
// the files its glob pattern (*, ? and [...], as the shell reads them) matches, sorted by name.
// Throws InputError naming the pattern when it matches nothing.
std::vector<std::string> data_files(const std::string& data);

// Rows of one file: of a CSV the records in bytes [begin, end) of its body (record starts), of an
// NPY the rows [begin, end); `table` is what read_part last read.
struct Part {
  std::shared_ptr<FileBytes> bytes;   // parts of one file share its bytes
  std::string path;
  std::size_t begin = 0, end = 0, first_line = 1;
  Table table;
};
// A whole file as one part (`empty`: none of its rows, only its columns).
Part whole_file(const std::string& path, const LoadOptions& options, bool empty = false);
// Reads (again) the part's rows as the agreement says (empty: as the part reads them alone).
void read_part(Part& part, const LoadOptions& options, const PartAgreement& agreed = {});
// Throws InputError unless the part has the columns, in order, of `reference` (another part).
void check_same_columns(const Part& part, const Part& reference);

// What one read of several parts' rows would see of each column: the parts' ColumnSeen merged (text,
// numbers or times anywhere, all float32 everywhere, the least and greatest value).
std::vector<ColumnSeen> seen_of(const Table& table);
void merge_seen(std::vector<ColumnSeen>& into, const std::vector<ColumnSeen>& part);
// What the parts agree on, from the merged ColumnSeen of the whole table (as one reader decides: a
// string column when text was read, or numbers and dates; the origin the whole range chooses).
PartAgreement agreement_of(const std::vector<ColumnSeen>& whole);
// Whether a part read without the agreement would read otherwise under it.
bool reads_otherwise(const Table& part, const PartAgreement& agreed);

// The string columns' categories of parts, merged: per column the sorted union (empty for numbers).
std::vector<std::vector<std::string>> categories_of(const Table& part, const PartAgreement& agreed);
void merge_categories(std::vector<std::vector<std::string>>& into, const std::vector<std::vector<std::string>>& part);
// Recodes the part's string columns to the whole table's categories (throws InputError naming
// `source` and the column when one has more distinct strings than float32 codes hold exactly).
void recode_part(Table& part, const std::vector<std::vector<std::string>>& whole, const PartAgreement& agreed,
                 const std::string& source);
// The whole table's exactness and time flags from each column's: exact where every part is, a time
// column where a part read dates and the column is not text.
void settle_flags(Table& part, const std::vector<char>& all_exact, const std::vector<char>& any_times,
                  const PartAgreement& agreed);

// The parts' rows one after another (columns, counts and warnings; each part's columns the same,
// already agreed), named `source`. An empty list is a logic error.
Table concatenate(std::vector<Table>&& parts, const std::string& source);

// The files of one table read in one process, each as a part, agreed and concatenated in order: the
// table one file holding all their rows (under the first file's header) reads. One file: load_table.
Table load_files(const std::vector<std::string>& paths, const std::string& source, const LoadOptions& options = {});
// load_files(data_files(data), data, options).
Table load_data(const std::string& data, const LoadOptions& options = {});

}  // namespace amortile
