// Tests for host/table: CSV (plain and gzip) and NPY loading.
#include "host/table.h"

#include "host/error.h"
#include "host/parse.h"
#include "host/parts.h"
#include "tests/test_files.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

using amortile::BadRows;
using amortile::InputError;
using amortile::LoadOptions;
using amortile::Table;
namespace fs = std::filesystem;

Table csv(const std::string& text, const std::string& name = "t.csv", LoadOptions options = {}) {
  return amortile::parse_csv(text.data(), text.size(), name, options);
}

// Runs `f`, expects an InputError whose message holds every one of `parts`.
void expect_input_error(const std::function<void()>& f, std::initializer_list<std::string> parts) {
  try {
    f();
  } catch (const InputError& e) {
    std::string msg = e.what();
    for (const std::string& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
    return;
  }
  ADD_FAILURE() << "no InputError thrown";
}

std::string csv_error(const std::string& text, LoadOptions options = {}) {
  try {
    csv(text, "t.csv", options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

// A fresh folder under the system temp folder, removed at exit.
const fs::path& temp_dir() {
  struct Dir {
    fs::path path;
    Dir() {
      std::random_device rd;
      path = fs::temp_directory_path() /
             ("amortile_test_table_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
      fs::create_directories(path);
    }
    ~Dir() {
      std::error_code ec;
      fs::remove_all(path, ec);
    }
  };
  static Dir dir;
  return dir.path;
}

std::string write_file(const std::string& name, const std::string& bytes) {
  fs::path p = temp_dir() / name;
  std::ofstream out(p, std::ios::binary);
  out.write(bytes.data(), std::streamsize(bytes.size()));
  EXPECT_TRUE(out.good());
  return p.string();
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::string write_gz(const std::string& name, const std::string& text) {
  std::string path = (temp_dir() / name).string();
  gzFile g = gzopen(path.c_str(), "wb9");
  EXPECT_NE(g, nullptr);
  EXPECT_EQ(gzwrite(g, text.data(), unsigned(text.size())), int(text.size()));
  EXPECT_EQ(gzclose(g), Z_OK);
  return path;
}

bool is_nan(float v) { return std::isnan(v); }

// ---------------------------------------------------------------------------------------------
// CSV

TEST(TableCsv, NumericColumnsAndSource) {
  Table t = csv("x,y\n1,2.5\n-3,4e2\n0.125,-0\n", "numbers.csv");
  EXPECT_EQ(t.source, "numbers.csv");
  ASSERT_EQ(t.rows, 3u);
  ASSERT_EQ(t.columns.size(), 2u);
  EXPECT_EQ(t.columns[0].name, "x");
  EXPECT_EQ(t.columns[1].name, "y");
  EXPECT_FALSE(t.columns[0].categorical());
  EXPECT_EQ(t.columns[0].values, (std::vector<float>{1.0f, -3.0f, 0.125f}));
  EXPECT_EQ(t.columns[1].values, (std::vector<float>{2.5f, 400.0f, 0.0f}));
  EXPECT_EQ(t.skipped_rows, 0u);
  EXPECT_EQ(t.column_index("y"), 1u);
  EXPECT_EQ(&t.column("x"), &t.columns[0]);
}

TEST(TableCsv, QuotedFieldsWithCommasAndEscapedQuotes) {
  Table t = csv("name,value\n\"a,b\",1\n\"say \"\"hi\"\"\",2\nplain,3\n\"\",4\n");
  ASSERT_EQ(t.rows, 4u);
  const auto& name = t.column("name");
  ASSERT_TRUE(name.categorical());
  // Sorted bytewise: "a,b" < "plain" < "say \"hi\"".
  EXPECT_EQ(name.categories, (std::vector<std::string>{"a,b", "plain", "say \"hi\""}));
  ASSERT_EQ(name.values.size(), 4u);
  EXPECT_EQ(name.values[0], 0.0f);
  EXPECT_EQ(name.values[1], 2.0f);
  EXPECT_EQ(name.values[2], 1.0f);
  EXPECT_TRUE(is_nan(name.values[3]));  // "" is an empty field
  EXPECT_EQ(t.column("value").values, (std::vector<float>{1, 2, 3, 4}));
}

TEST(TableCsv, QuotedHeaderNamesAndQuotedNewlines) {
  Table t = csv("\"first, name\",\"b \"\"q\"\"\"\n\"two\nlines\",\"7\"\n");
  ASSERT_EQ(t.columns.size(), 2u);
  EXPECT_EQ(t.columns[0].name, "first, name");
  EXPECT_EQ(t.columns[1].name, "b \"q\"");
  ASSERT_EQ(t.rows, 1u);
  EXPECT_EQ(t.columns[0].categories, (std::vector<std::string>{"two\nlines"}));
  EXPECT_EQ(t.columns[1].values, (std::vector<float>{7.0f}));  // a quoted number is a number
}

TEST(TableCsv, CrLfBomAndLoneCr) {
  Table t = csv("\xEF\xBB\xBFx,y\r\n1,2\r\n3,4\r\n");
  ASSERT_EQ(t.columns.size(), 2u);
  EXPECT_EQ(t.columns[0].name, "x");  // no BOM in the name
  EXPECT_EQ(t.columns[1].name, "y");  // no CR in the name
  ASSERT_EQ(t.rows, 2u);
  EXPECT_EQ(t.columns[0].values, (std::vector<float>{1, 3}));
  EXPECT_EQ(t.columns[1].values, (std::vector<float>{2, 4}));

  Table cr = csv("a,b\r5,6\r7,8");
  ASSERT_EQ(cr.rows, 2u);
  EXPECT_EQ(cr.columns[1].values, (std::vector<float>{6, 8}));

  // CRLF with strings: the CR is not part of the last field.
  Table s = csv("k,s\r\n1,abc\r\n2,abd\r\n");
  EXPECT_EQ(s.column("s").categories, (std::vector<std::string>{"abc", "abd"}));
}

TEST(TableCsv, EmptyFieldsAreNaN) {
  Table t = csv("a,b,c\n1,,x\n,2,\n,,\n");
  ASSERT_EQ(t.rows, 3u);
  const auto& a = t.column("a").values;
  const auto& b = t.column("b").values;
  const auto& c = t.column("c");
  EXPECT_EQ(a[0], 1.0f);
  EXPECT_TRUE(is_nan(a[1]));
  EXPECT_TRUE(is_nan(a[2]));
  EXPECT_TRUE(is_nan(b[0]));
  EXPECT_EQ(b[1], 2.0f);
  EXPECT_TRUE(is_nan(b[2]));
  EXPECT_EQ(c.categories, (std::vector<std::string>{"x"}));
  EXPECT_EQ(c.values[0], 0.0f);
  EXPECT_TRUE(is_nan(c.values[1]));
  EXPECT_TRUE(is_nan(c.values[2]));
}

TEST(TableCsv, StringCodesFollowSortedCategories) {
  Table t = csv("city\nparis\namsterdam\nzurich\nparis\nberlin\namsterdam\n");
  const auto& c = t.column("city");
  EXPECT_EQ(c.categories, (std::vector<std::string>{"amsterdam", "berlin", "paris", "zurich"}));
  EXPECT_EQ(c.values, (std::vector<float>{2, 0, 3, 2, 1, 0}));
}

TEST(TableCsv, NanAndInfSpelledOut) {
  Table t = csv("v\nnan\nNaN\ninf\n-inf\nINF\nInfinity\n+2.5\n1e-50\n-1e-50\n 3 \n");
  const auto& v = t.column("v");
  EXPECT_FALSE(v.categorical());
  ASSERT_EQ(v.values.size(), 10u);
  EXPECT_TRUE(is_nan(v.values[0]));
  EXPECT_TRUE(is_nan(v.values[1]));
  const float inf = std::numeric_limits<float>::infinity();
  EXPECT_EQ(v.values[2], inf);
  EXPECT_EQ(v.values[3], -inf);
  EXPECT_EQ(v.values[4], inf);
  EXPECT_EQ(v.values[5], inf);
  EXPECT_EQ(v.values[6], 2.5f);
  EXPECT_EQ(v.values[7], 0.0f);  // underflow: zero, not an error
  EXPECT_EQ(v.values[8], 0.0f);
  EXPECT_TRUE(std::signbit(v.values[8]));
  EXPECT_EQ(v.values[9], 3.0f);  // blanks around an unquoted field are dropped
}

TEST(TableCsv, ColumnTurningIntoStringsLateIsReparsed) {
  // "k" looks numeric for three rows; its numbers must come back as their text.
  Table t = csv("k,n\n1,1\n2,2\n10,3\nx,4\n1.0,5\n");
  const auto& k = t.column("k");
  ASSERT_TRUE(k.categorical());
  EXPECT_EQ(k.categories, (std::vector<std::string>{"1", "1.0", "10", "2", "x"}));
  EXPECT_EQ(k.values, (std::vector<float>{0, 3, 2, 4, 1}));
  EXPECT_EQ(t.column("n").values, (std::vector<float>{1, 2, 3, 4, 5}));
  EXPECT_EQ(t.rows, 5u);
}

TEST(TableCsv, StringColumnAfterEmptyFields) {
  Table t = csv("a,b\n,1\nfoo,2\nbar,3\n");
  const auto& a = t.column("a");
  EXPECT_EQ(a.categories, (std::vector<std::string>{"bar", "foo"}));
  ASSERT_EQ(a.values.size(), 3u);
  EXPECT_TRUE(is_nan(a.values[0]));
  EXPECT_EQ(a.values[1], 1.0f);
  EXPECT_EQ(a.values[2], 0.0f);
}

TEST(TableCsv, TrailingNewlinesAndBlankLines) {
  EXPECT_EQ(csv("a\n1\n2").rows, 2u);
  EXPECT_EQ(csv("a\n1\n2\n").rows, 2u);
  EXPECT_EQ(csv("a\n1\n2\n\n").rows, 2u);
  EXPECT_EQ(csv("a\n1\n2\r\n\r\n").rows, 2u);
  EXPECT_EQ(csv("a,b\n1,2\n3,4\n   \n").rows, 2u);
  EXPECT_EQ(csv("a,b\n1,2\n\n3,4\n").rows, 2u);
}

TEST(TableCsv, HeaderOnly) {
  Table t = csv("a,b\n");
  EXPECT_EQ(t.rows, 0u);
  ASSERT_EQ(t.columns.size(), 2u);
  EXPECT_EQ(t.columns[1].name, "b");
  EXPECT_TRUE(t.columns[0].values.empty());
  EXPECT_EQ(csv("only").columns.size(), 1u);
}

TEST(TableCsv, EmptyFile) {
  expect_input_error([] { csv("", "e.csv"); }, {"e.csv: empty file, expected a header row"});
  expect_input_error([] { csv("\n\n", "e.csv"); }, {"e.csv: empty file"});
  expect_input_error([] { csv("\xEF\xBB\xBF", "e.csv"); }, {"e.csv: empty file"});
}

TEST(TableCsv, WrongFieldCount) {
  EXPECT_NE(csv_error("a,b\n1,2\n3\n4,5\n").find("t.csv:3: expected 2 fields, found 1"), std::string::npos)
      << csv_error("a,b\n1,2\n3\n4,5\n");
  EXPECT_NE(csv_error("a,b\n1,2\n4,5,6\n").find("t.csv:3: expected 2 fields, found 3"), std::string::npos);
  // Lines are counted through quoted newlines: the bad record starts on line 4.
  std::string msg = csv_error("a,b\n\"x\ny\",1\n2\n");
  EXPECT_NE(msg.find("t.csv:4: expected 2 fields, found 1"), std::string::npos) << msg;
  // Blank lines count too.
  msg = csv_error("a,b\n\n1,2\n\n3\n");
  EXPECT_NE(msg.find("t.csv:5:"), std::string::npos) << msg;
}

TEST(TableCsv, SkipBadRows) {
  LoadOptions skip;
  skip.bad_rows = BadRows::Skip;
  Table t = csv("a,b\n1,2\n3\n4,5,6\n7,8\n", "t.csv", skip);
  EXPECT_EQ(t.rows, 2u);
  EXPECT_EQ(t.skipped_rows, 2u);
  EXPECT_EQ(t.column("a").values, (std::vector<float>{1, 7}));
  EXPECT_EQ(t.column("b").values, (std::vector<float>{2, 8}));
  // Skipped rows do not decide column types.
  Table s = csv("a,b\n1,2\nword\n3,4\n", "t.csv", skip);
  EXPECT_FALSE(s.column("a").categorical());
  EXPECT_EQ(s.skipped_rows, 1u);
}

TEST(TableCsv, UnterminatedQuote) {
  std::string msg = csv_error("a,b\n1,2\n\"x,3\n4,5\n");
  EXPECT_NE(msg.find("t.csv:3:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unterminated"), std::string::npos) << msg;
  msg = csv_error("\"a,b\n1,2\n");
  EXPECT_NE(msg.find("t.csv:1:"), std::string::npos) << msg;
}

TEST(TableCsv, CharacterAfterClosingQuote) {
  std::string msg = csv_error("a\n1\n\"x\"y\n");
  EXPECT_NE(msg.find("t.csv:3:"), std::string::npos) << msg;
}

TEST(TableCsv, DuplicateColumnNames) {
  std::string msg = csv_error("a,b,a\n1,2,3\n");
  EXPECT_NE(msg.find("t.csv:1:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("duplicate column name 'a'"), std::string::npos) << msg;
}

TEST(TableCsv, OutOfRangeNumber) {
  std::string msg = csv_error("a,b\n1,2\n3,1e50\n");
  EXPECT_NE(msg.find("t.csv:3:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'b'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1e50"), std::string::npos) << msg;
  EXPECT_NE(csv_error("a\n-1e39\n").find("t.csv:2:"), std::string::npos);
  // In a column that turns out to hold strings it is just text.
  Table t = csv("a\n1e50\nfoo\n");
  EXPECT_EQ(t.column("a").categories, (std::vector<std::string>{"1e50", "foo"}));
}

TEST(TableCsv, Utf8IsCheckedAndStrayBytesAreBadRows) {
  // Valid UTF-8 of every length is text: two-, three- and four-byte sequences.
  Table ok = csv("a,b\n1,caf\xc3\xa9\n2,\xe6\x97\xa5\n3,\xf0\x9f\x98\x80\n4,tab\there\n");
  EXPECT_EQ(ok.column("b").categories,
            (std::vector<std::string>{"caf\xc3\xa9", "tab\there", "\xe6\x97\xa5", "\xf0\x9f\x98\x80"}));
  struct Case { std::string field, says; };
  const std::vector<Case> cases = {
      {"x\xff", "invalid UTF-8 (byte 0xff at byte 2"},
      {"\xc0\xaf", "invalid UTF-8 (byte 0xc0"},             // overlong '/'
      {"\xe0\x80\xaf", "invalid UTF-8 (byte 0xe0"},         // overlong, three bytes
      {"\xed\xa0\x80", "invalid UTF-8 (byte 0xed"},         // a UTF-16 surrogate
      {"\xf4\x90\x80\x80", "invalid UTF-8 (byte 0xf4"},     // above U+10FFFF
      {"ab\xe2\x82", "invalid UTF-8 (byte 0xe2 at byte 3"}, // cut short
      {"\x80", "invalid UTF-8 (byte 0x80 at byte 1"},       // a lone continuation byte
      {std::string("1\0" "2", 3), "stray control byte 0x00 at byte 2"},
      {"\x1b[31m", "stray control byte 0x1b"},
      {"x\x7f", "stray control byte 0x7f"},
  };
  for (const Case& c : cases) {
    const std::string text = "a,b\n1,fine\n2," + c.field + "\n3,also\n";
    expect_input_error([&] { csv(text); }, {"t.csv:3: column 'b' (2): " + c.says});
    // Skipped whole: no column holds a value of the bad row.
    LoadOptions skip;
    skip.bad_rows = BadRows::Skip;
    Table t = csv(text, "t.csv", skip);
    EXPECT_EQ(t.rows, 2u) << c.says;
    EXPECT_EQ(t.skipped_rows, 1u);
    EXPECT_EQ(t.column("a").values, (std::vector<float>{1, 3}));
    EXPECT_EQ(t.column("b").categories, (std::vector<std::string>{"also", "fine"}));
  }
  // In a column that is otherwise numeric, too; and in the header, always an error.
  expect_input_error([] { csv("a,b\n1,2\n3,4\xff\n"); }, {"t.csv:3: column 'b' (2): invalid UTF-8"});
  expect_input_error([] { csv("a,b\xfe\n1,2\n"); }, {"t.csv:1: header field 2: invalid UTF-8 (byte 0xfe"});
  // After a closing quote, an unprintable byte is shown in hex.
  expect_input_error([] { csv("a\n\"x\"\x01\n"); }, {"t.csv:2: unexpected character 0x01 after a closing quote"});
  // Bytes of a binary file: a clear error, never a crash (the fuzzer covers the rest).
  std::string binary;
  std::uint32_t x = 12345;
  for (int i = 0; i < 4096; ++i) {
    x = x * 1664525u + 1013904223u;
    binary += (char)(x >> 24);
  }
  const std::string msg = csv_error("a,b\n" + binary);
  EXPECT_EQ(msg.rfind("t.csv:", 0), 0u) << msg;
}

TEST(TableCsv, TenThousandColumns) {
  const int n = 10000;
  std::string text;
  for (int c = 0; c < n; ++c) {
    text += c ? ",c" : "c";
    text += std::to_string(c);
  }
  text += "\n";
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < n; ++c) {
      if (c) text += ",";
      text += std::to_string(c * 10 + r);
    }
    text += "\n";
  }
  Table t = csv(text);
  ASSERT_EQ(t.columns.size(), (std::size_t)n);
  EXPECT_EQ(t.rows, 3u);
  EXPECT_EQ(t.column("c0").values, (std::vector<float>{0, 1, 2}));
  EXPECT_EQ(t.column("c9999").values, (std::vector<float>{99990, 99991, 99992}));
  EXPECT_EQ(t.column_index("c5000"), 5000u);
  // One field short in the last row, at the end of 10,000.
  text.erase(text.rfind(','));
  text += "\n";
  expect_input_error([&] { csv(text); }, {"t.csv:4: expected 10000 fields, found 9999"});
}

TEST(TableCsv, HundredMegabyteLines) {
  const std::size_t big = std::size_t(100) << 20;
  // One quoted field of 100 MB (with a comma inside) is one string.
  {
    std::string text = "a,b\n\"";
    text.append(big, 'x');
    text[text.size() - big / 2] = ',';
    text += "\",1\n\"y\",2\n";
    Table t = csv(text);
    EXPECT_EQ(t.rows, 2u);
    ASSERT_EQ(t.column("a").categories.size(), 2u);
    EXPECT_EQ(t.column("a").categories[0].size(), big);
    EXPECT_EQ(t.column("b").values, (std::vector<float>{1, 2}));
  }
  // A line of 50 million fields in a 2-column table: counted, not kept, and named in the error.
  {
    std::string text = "a,b\n1,2\n";
    text.reserve(text.size() + big + 2);
    for (std::size_t i = 0; i < big / 2; ++i) text += "1,";
    text += "1\n";
    expect_input_error([&] { csv(text); }, {"t.csv:3: expected 2 fields, found 52428801"});
    LoadOptions skip;
    skip.bad_rows = BadRows::Skip;
    Table t = csv(text, "t.csv", skip);
    EXPECT_EQ(t.rows, 1u);
    EXPECT_EQ(t.skipped_rows, 1u);
  }
  // A 100 MB header of empty names: more columns than a table may have.
  {
    std::string text(big, ',');
    text += "\n";
    expect_input_error([&] { csv(text); }, {"t.csv:1: the header has 104857601 fields, more than the 1048576"});
  }
}

TEST(TableCsv, UnknownColumn) {
  Table t = csv("a,b\n1,2\n", "cols.csv");
  expect_input_error([&] { t.column_index("z"); }, {"unknown column 'z' in cols.csv; it has: a, b"});
}

// The optimal string alignment distance, against values worked by hand.
TEST(TableNames, EditDistance) {
  using amortile::edit_distance;
  EXPECT_EQ(edit_distance("", ""), 0u);
  EXPECT_EQ(edit_distance("", "abc"), 3u);
  EXPECT_EQ(edit_distance("abc", ""), 3u);
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3u);   // k->s, e->i, +g
  EXPECT_EQ(edit_distance("flaw", "lawn"), 2u);        // -f, +n
  EXPECT_EQ(edit_distance("ab", "ba"), 1u);            // one transposition
  EXPECT_EQ(edit_distance("sepal_lenght", "sepal_length"), 1u);
  EXPECT_EQ(edit_distance("ca", "abc"), 3u);           // OSA edits no substring twice (Damerau proper: 2)
  EXPECT_EQ(edit_distance("Species", "species"), 0u);  // case is ignored
  EXPECT_EQ(edit_distance("colour-by", "color-by"), 1u);
}

// "did you mean" only for near misses: distance <= max(1, size / 3) and less than the size.
TEST(TableNames, UnknownColumnSuggestsTheClosest) {
  Table t = csv("sepal_length,sepal_width,petal_length,species\n1,2,3,x\n", "iris.csv");
  expect_input_error([&] { t.column_index("sepal_lenght"); },
                     {"unknown column 'sepal_lenght' in iris.csv (did you mean 'sepal_length'?); it has: sepal_length, "
                      "sepal_width, petal_length, species"});
  expect_input_error([&] { t.column_index("Species"); }, {"(did you mean 'species'?)"});
  expect_input_error([&] { t.column_index("sepal_widht"); }, {"(did you mean 'sepal_width'?)"});
  // Two at the same distance: both, in the table's order.
  Table u = csv("day1,day2,hour\n1,2,3\n", "u.csv");
  expect_input_error([&] { u.column_index("day"); }, {"(did you mean 'day1' or 'day2'?)"});
  auto message = [&](const Table& table, const std::string& name) {
    try {
      table.column_index(name);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  expect_input_error([&] { t.column_index("sepal_len"); }, {"(did you mean 'sepal_length'?)"});   // 3 edits, 9 / 3
  for (const char* far : {"delay", "sepal", "z", "sepal_l"}) {   // sepal_l: 5 edits from sepal_length, more than 7 / 3
    const std::string msg = message(t, far);
    EXPECT_NE(msg.find("unknown column"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("did you mean"), std::string::npos) << far << ": " << msg;
  }
  EXPECT_EQ(amortile::did_you_mean("aggregat", {"out", "aggregate", "summary"}, "--"), " (did you mean '--aggregate'?)");
  EXPECT_EQ(amortile::did_you_mean("x", {"x-range", "y"}, "--"), "");
  EXPECT_EQ(amortile::did_you_mean("ab", {"ba", "abc", "xy"}), " (did you mean 'ba' or 'abc'?)");
}

// The bad-row messages name the option that skips such rows.
TEST(TableCsv, BadRowMessagesNameTheOption) {
  EXPECT_NE(csv_error("a,b\n1,2\n3\n").find("t.csv:3: expected 2 fields, found 1 (give --bad-rows skip to drop such rows)"),
            std::string::npos)
      << csv_error("a,b\n1,2\n3\n");
  EXPECT_NE(csv_error("a,b\n1,2\n3,\x01\n").find("(give --bad-rows skip to drop such rows)"), std::string::npos)
      << csv_error("a,b\n1,2\n3,\x01\n");
}

// ---------------------------------------------------------------------------------------------
// Delimiters

LoadOptions with_delimiter(char d) {
  LoadOptions o;
  o.delimiter = d;
  return o;
}

TEST(TableDelimiter, SemicolonTabPipeAndSpace) {
  for (char d : {';', '\t', '|', ' '}) {
    const std::string sep(1, d);
    const std::string text = "a" + sep + "b" + sep + "s\n1" + sep + "2.5" + sep + "x\n3" + sep + sep + "y\n" + "-4" + sep +
                             "1e3" + sep + "x\n";
    Table t = csv(text, "t.csv", with_delimiter(d));
    ASSERT_EQ(t.columns.size(), 3u) << int(d);
    ASSERT_EQ(t.rows, 3u) << int(d);
    EXPECT_EQ(t.column("a").values, (std::vector<float>{1, 3, -4})) << int(d);
    EXPECT_EQ(t.column("b").values[0], 2.5f) << int(d);
    EXPECT_TRUE(is_nan(t.column("b").values[1])) << int(d);   // an empty field between two delimiters
    EXPECT_EQ(t.column("b").values[2], 1000.0f) << int(d);
    EXPECT_EQ(t.column("s").categories, (std::vector<std::string>{"x", "y"})) << int(d);
  }
  // Tab-separated: spaces around fields are still blanks, and a tab is never one.
  Table t = csv("a\tb\tc\n 1 \t\t 3\n", "t.tsv", with_delimiter('\t'));
  EXPECT_EQ(t.column("a").values[0], 1.0f);
  EXPECT_TRUE(is_nan(t.column("b").values[0]));
  EXPECT_EQ(t.column("c").values[0], 3.0f);
  // Commas are data under another delimiter (here: a string column "1,5").
  Table c = csv("a;b\n1,5;2\n", "t.csv", with_delimiter(';'));
  EXPECT_EQ(c.column("a").categories, (std::vector<std::string>{"1,5"}));
  EXPECT_EQ(c.column("b").values[0], 2.0f);
  // The field count is checked against the header's, in the delimiter's fields.
  const std::string msg = csv_error("a;b\n1;2\n3\n", with_delimiter(';'));
  EXPECT_NE(msg.find("t.csv:3: expected 2 fields, found 1"), std::string::npos) << msg;
}

TEST(TableDelimiter, QuotedFieldsHoldTheDelimiter) {
  Table t = csv("\"a;1\";b\n\"x;y\" ; 2\n\"say \"\"hi\"\";\";\n\"\"\"q\";3\n", "t.csv", with_delimiter(';'));
  ASSERT_EQ(t.columns.size(), 2u);
  EXPECT_EQ(t.columns[0].name, "a;1");
  ASSERT_EQ(t.rows, 3u);
  EXPECT_EQ(t.columns[0].categories, (std::vector<std::string>{"\"q", "say \"hi\";", "x;y"}));
  EXPECT_EQ(t.column("b").values[0], 2.0f);
  EXPECT_TRUE(is_nan(t.column("b").values[1]));   // "say ""hi"";" then an empty field
  EXPECT_EQ(t.column("b").values[2], 3.0f);
  // After a closing quote comes the delimiter (or the line end), not a comma.
  const std::string msg = csv_error("a;b\n\"x\",2\n", with_delimiter(';'));
  EXPECT_NE(msg.find("t.csv:2: unexpected character ','"), std::string::npos) << msg;
}

// A column that turns into strings late makes the reader parse the file again: with the delimiter.
TEST(TableDelimiter, ReparseKeepsTheDelimiter) {
  std::string text = "n|s\n";
  for (int i = 0; i < 1000; ++i) text += std::to_string(i) + "|" + (i == 999 ? "word" : std::to_string(i % 3)) + "\n";
  Table t = csv(text, "t.csv", with_delimiter('|'));
  ASSERT_EQ(t.rows, 1000u);
  EXPECT_EQ(t.column("n").values[998], 998.0f);
  ASSERT_TRUE(t.column("s").categorical());
  EXPECT_EQ(t.column("s").categories, (std::vector<std::string>{"0", "1", "2", "word"}));
  EXPECT_EQ(t.column("s").values[5], 2.0f);   // "2"
}

TEST(TableDelimiter, GzipFilesToo) {
  std::string text = "a;b\n";
  for (int i = 0; i < 3000; ++i) text += std::to_string(i) + ";" + std::to_string(2 * i) + "\n";
  const std::string path = write_gz("semi.csv.gz", text);
  Table t = amortile::load_table(path, with_delimiter(';'));
  ASSERT_EQ(t.rows, 3000u);
  EXPECT_EQ(t.column("b").values[2999], 5998.0f);
  expect_input_error([&] { amortile::load_table(path); }, {path + ":1: the header is one field, 'a;b'", "--delimiter ';'"});
}

// Without --delimiter, a header that is one unquoted field holding ';', tabs or '|' is an error that
// names the delimiter to give; a quoted one, or one read with --delimiter ',', is one column.
TEST(TableDelimiter, OneFieldHeaderSuggestsTheDelimiter) {
  std::string msg = csv_error("day;hour;delay\n1;2;3\n");
  EXPECT_NE(msg.find("t.csv:1: the header is one field, 'day;hour;delay', holding ';' 2 times: the file looks "
                     "';'-separated; give --delimiter ';'"),
            std::string::npos)
      << msg;
  msg = csv_error("day\thour\tdelay\n1\t2\t3\n");
  EXPECT_NE(msg.find("'day\\thour\\tdelay', holding tab 2 times: the file looks tab-separated; give --delimiter tab"),
            std::string::npos)
      << msg;
  msg = csv_error("a|b\n1|2\n");
  EXPECT_NE(msg.find("holding '|' 1 time: the file looks '|'-separated; give --delimiter '|'"), std::string::npos) << msg;
  // Mostly one, a little of another: the one it holds most.
  msg = csv_error("a;b;c|d\n");
  EXPECT_NE(msg.find("give --delimiter ';'"), std::string::npos) << msg;
  // A header only, and a UTF-8 byte order mark: the same.
  EXPECT_NE(csv_error("\xEF\xBB\xBF" "a;b\n").find("give --delimiter ';'"), std::string::npos);
  // No error: quoted, an explicit comma, more than one field, or nothing that looks like a delimiter.
  Table q = csv("\"a;b\"\n1\n");
  EXPECT_EQ(q.columns[0].name, "a;b");
  Table e = csv("a;b\nx;y\n", "t.csv", with_delimiter(','));
  ASSERT_EQ(e.columns.size(), 1u);
  EXPECT_EQ(e.columns[0].categories, (std::vector<std::string>{"x;y"}));
  Table two = csv("a;b,c\n1,2\n");
  EXPECT_EQ(two.columns[0].name, "a;b");
  Table one = csv("value\n1\n");
  EXPECT_EQ(one.columns[0].name, "value");
}

TEST(TableTime, FormatTimeReadsBack) {
  using amortile::format_time;
  EXPECT_EQ(format_time(0), "1970-01-01");
  EXPECT_EQ(format_time(1709296200), "2024-03-01T12:30:00Z");   // 19783 days + 45000 s
  EXPECT_EQ(format_time(1709296200.25), "2024-03-01T12:30:00.25Z");
  EXPECT_EQ(format_time(-1), "1969-12-31T23:59:59Z");
  EXPECT_EQ(format_time(951782400), "2000-02-29");               // a leap day
  EXPECT_EQ(format_time(-62167219200.0), "0000-01-01");
  EXPECT_EQ(format_time(253402300799.0), "9999-12-31T23:59:59Z");
  EXPECT_EQ(format_time(1e15), "1000000000000000");             // beyond year 9999: the number
  for (double t : {0.0, 1709296200.0, 1709296200.5, -86400.0 * 365 * 300 + 17, 86399.0, 1e9 + 0.125}) {
    double back = -1;
    ASSERT_TRUE(amortile::parse_time(format_time(t), back)) << format_time(t);
    EXPECT_EQ(back, t) << format_time(t);
  }
}

// ---------------------------------------------------------------------------------------------
// Missing values spelled as words, warnings, dates

const std::vector<std::string> kPandasNa = {"",     "#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN",
                                            "-nan", "1.#IND", "1.#QNAN", "<NA>", "N/A",   "NA",       "NULL",
                                            "NaN",  "None", "n/a",    "nan",  "null"};

TEST(TableCsv, PandasMissingSpellingsInNumericColumns) {
  for (const std::string& na : kPandasNa) {
    // Before, between and after numbers; quoted too.
    Table t = csv("v,w\n" + na + ",0\n1.5,0\n" + na + ",0\n2,0\n\"" + na + "\",0\n");
    const auto& v = t.column("v");
    EXPECT_FALSE(v.categorical()) << "'" << na << "'";
    EXPECT_FALSE(v.time);
    ASSERT_EQ(v.values.size(), 5u);
    EXPECT_TRUE(is_nan(v.values[0])) << na;
    EXPECT_EQ(v.values[1], 1.5f) << na;
    EXPECT_TRUE(is_nan(v.values[2])) << na;
    EXPECT_EQ(v.values[3], 2.0f) << na;
    EXPECT_TRUE(is_nan(v.values[4])) << na;
    EXPECT_TRUE(t.warnings.empty());
  }
  // All of them in one column.
  std::string text = "v\n";
  for (const std::string& na : kPandasNa) text += (na.empty() ? "\"\"" : na) + "\n3\n";
  Table t = csv(text);
  const auto& v = t.column("v");
  ASSERT_FALSE(v.categorical());
  ASSERT_EQ(v.values.size(), 2 * kPandasNa.size());
  for (std::size_t i = 0; i < kPandasNa.size(); ++i) {
    EXPECT_TRUE(is_nan(v.values[2 * i])) << kPandasNa[i];
    EXPECT_EQ(v.values[2 * i + 1], 3.0f);
  }
  // Case-sensitive as pandas: "Null" and "na" are text. "nan" in any case stays a number (NaN).
  EXPECT_TRUE(csv("v\n1\nNull\n").column("v").categorical());
  EXPECT_TRUE(csv("v\n1\nna\n").column("v").categorical());
  EXPECT_FALSE(csv("v\n1\nNAN\nnAn\n").column("v").categorical());
}

TEST(TableCsv, PandasMissingSpellingsInStringColumns) {
  for (const std::string& na : kPandasNa) {
    Table t = csv("s,w\n" + na + ",0\nb,0\n" + na + ",0\na,0\n");
    const auto& s = t.column("s");
    ASSERT_TRUE(s.categorical()) << na;
    EXPECT_EQ(s.categories, (std::vector<std::string>{"a", "b"})) << na;  // no category for it
    EXPECT_TRUE(is_nan(s.values[0])) << na;
    EXPECT_EQ(s.values[1], 1.0f);
    EXPECT_TRUE(is_nan(s.values[2])) << na;
    EXPECT_EQ(s.values[3], 0.0f);
  }
  // After numbers (the column is parsed again as strings): still missing, and the numbers' text back.
  Table t = csv("s\n1\nNA\nx\nnull\n2.0\n");
  const auto& s = t.column("s");
  EXPECT_EQ(s.categories, (std::vector<std::string>{"1", "2.0", "x"}));
  ASSERT_EQ(s.values.size(), 5u);
  EXPECT_EQ(s.values[0], 0.0f);
  EXPECT_TRUE(is_nan(s.values[1]));
  EXPECT_EQ(s.values[2], 2.0f);
  EXPECT_TRUE(is_nan(s.values[3]));
  EXPECT_EQ(s.values[4], 1.0f);
  // Other cases of the words are categories; so is "NAN" (only "nan", "NaN", "-nan", "-NaN" are missing).
  Table c = csv("s\nx\nNAN\nNull\nnan\nNA\n");
  EXPECT_EQ(c.column("s").categories, (std::vector<std::string>{"NAN", "Null", "x"}));
  // "NAN" read first as a number (NaN) comes back as text when the column turns out to hold strings.
  Table late = csv("s\nNAN\nx\n");
  EXPECT_EQ(late.column("s").categories, (std::vector<std::string>{"NAN", "x"}));
}

TEST(TableCsv, ExtraNaValues) {
  LoadOptions o;
  o.na_values = {"-999", "missing", "?"};
  Table t = csv("v,s\n1,a\n-999,?\nmissing,b\n\"?\",missing\n-999.0,NA\n2,-999\n", "t.csv", o);
  const auto& v = t.column("v");
  ASSERT_FALSE(v.categorical());
  ASSERT_EQ(v.values.size(), 6u);
  EXPECT_EQ(v.values[0], 1.0f);
  EXPECT_TRUE(is_nan(v.values[1]));  // a number, matched by its text
  EXPECT_TRUE(is_nan(v.values[2]));
  EXPECT_TRUE(is_nan(v.values[3]));  // quoted
  EXPECT_EQ(v.values[4], -999.0f);   // another text of the same number is not matched
  EXPECT_EQ(v.values[5], 2.0f);
  const auto& s = t.column("s");
  EXPECT_EQ(s.categories, (std::vector<std::string>{"a", "b"}));  // "?", "missing", "NA", "-999": missing
  for (std::size_t r : {1u, 3u, 4u, 5u}) EXPECT_TRUE(is_nan(s.values[r])) << r;
  EXPECT_TRUE(t.warnings.empty());
  // Without them, the same file has string columns.
  EXPECT_TRUE(csv("v\n1\nmissing\n").column("v").categorical());
}

std::string numbers_with(std::size_t numbers, std::size_t words, const std::string& word, std::size_t every) {
  std::string text = "id,v\n";
  std::size_t w = 0;
  for (std::size_t i = 0; i < numbers + words; ++i) {
    const bool is_word = w < words && i % every == every - 1;
    text += std::to_string(i) + "," + (is_word ? word : std::to_string(i * 3 % 1000)) + "\n";
    w += is_word;
  }
  return text;
}

TEST(TableCsv, MostlyNumericColumnWarns) {
  // 1000 numbers and 3 'x', at rows 299, 599 and 899 (0-based), on lines 301, 601 and 901.
  Table t = csv(numbers_with(1000, 3, "x", 300), "mostly.csv");
  const auto& v = t.column("v");
  ASSERT_TRUE(v.categorical());  // kept as strings: nothing dropped
  EXPECT_EQ(v.values.size(), 1003u);
  EXPECT_FALSE(t.column("id").categorical());
  ASSERT_EQ(t.warnings.size(), 1u);
  const std::string& w = t.warnings[0];
  for (const char* part : {"mostly.csv", "column 'v' (2)", "3 of its 1003 values are not numbers",
                           "the first 'x' on line 301", "--na-values x"})
    EXPECT_NE(w.find(part), std::string::npos) << "'" << part << "' not in: " << w;
  // As the warning says: with --na-values x it is a numeric column, no warning.
  LoadOptions o;
  o.na_values = {"x"};
  Table fixed = csv(numbers_with(1000, 3, "x", 300), "mostly.csv", o);
  EXPECT_FALSE(fixed.column("v").categorical());
  EXPECT_TRUE(is_nan(fixed.column("v").values[299]));
  EXPECT_TRUE(fixed.warnings.empty());

  // Several distinct words, the first one first.
  Table two = csv("v\n1\n2\nfoo\n3\nbar\nfoo\n4\n5\n");
  ASSERT_EQ(two.warnings.size(), 1u);
  EXPECT_NE(two.warnings[0].find("3 of its 8 values"), std::string::npos) << two.warnings[0];
  EXPECT_NE(two.warnings[0].find("the first 'foo' on line 4"), std::string::npos) << two.warnings[0];
  EXPECT_NE(two.warnings[0].find("--na-values foo,bar"), std::string::npos) << two.warnings[0];
}

TEST(TableCsv, MostlyNumericWarningRule) {
  // At most 10 such fields, or at most 1% of the non-missing ones; and fewer than the numbers.
  EXPECT_EQ(csv(numbers_with(1000, 10, "x", 50)).warnings.size(), 1u);
  EXPECT_EQ(csv(numbers_with(1000, 11, "x", 50)).warnings.size(), 0u);    // 11 > 10 and > 1% of 1011
  EXPECT_EQ(csv(numbers_with(2000, 20, "x", 50)).warnings.size(), 1u);    // 20 = 1% of 2020 (floor)
  EXPECT_EQ(csv(numbers_with(2000, 21, "x", 50)).warnings.size(), 0u);
  EXPECT_EQ(csv("v\n1\nx\ny\n").warnings.size(), 0u);                      // not fewer than the numbers
  EXPECT_EQ(csv("v\n1\n2\nx\n").warnings.size(), 1u);
  // A column of words never warns; nor does one of words with a few numbers.
  EXPECT_TRUE(csv("city\nparis\n1\nberlin\n").warnings.empty());
  // Missing values do not count.
  EXPECT_EQ(csv("v\n1\nNA\n\nnull\nx\n2\n").warnings.size(), 1u);
  // Dates but for a few words: the same warning, about dates.
  Table d = csv("t\n2024-03-01\n2024-03-02\n2024-03-03\nsoon\n", "d.csv");
  ASSERT_TRUE(d.column("t").categorical());
  ASSERT_EQ(d.warnings.size(), 1u);
  EXPECT_NE(d.warnings[0].find("1 of its 4 values is not a date, the first 'soon' on line 5"), std::string::npos)
      << d.warnings[0];
  // Flights: its string columns are real ones.
  Table f = amortile::load_table(AMORTILE_SOURCE_DIR "/data/flights-100k.csv");
  EXPECT_TRUE(f.warnings.empty());
}

TEST(TableTime, ParseTimeEpochSeconds) {
  auto t = [](const char* text) {
    double s = std::numeric_limits<double>::quiet_NaN();
    EXPECT_TRUE(amortile::parse_time(text, s)) << text;
    return s;
  };
  EXPECT_EQ(t("1970-01-01"), 0.0);
  EXPECT_EQ(t("1970-01-02"), 86400.0);
  EXPECT_EQ(t("2000-03-01"), 951868800.0);
  EXPECT_EQ(t("2024-02-29T12:30:00Z"), 1709209800.0);
  EXPECT_EQ(t("2024-02-29T12:30:00"), 1709209800.0);          // no offset: UTC
  EXPECT_EQ(t("2024-02-29 12:30:00"), 1709209800.0);
  EXPECT_EQ(t("2024-02-29t12:30:00z"), 1709209800.0);
  EXPECT_EQ(t("2024-02-29T12:30"), 1709209800.0);             // no seconds
  EXPECT_EQ(t("2024-02-29T12:30:00+02:00"), 1709209800.0 - 7200);
  EXPECT_EQ(t("2024-02-29T12:30:00-05:30"), 1709209800.0 + 19800);
  EXPECT_EQ(t("2024-02-29T12:30+02:00"), 1709209800.0 - 7200);
  EXPECT_EQ(t("2024-02-29T00:30:00+01:00"), 1709164800.0 - 1800);   // the day before in UTC
  EXPECT_EQ(t("2024-03-01"), 1709251200.0);
  EXPECT_EQ(t("2024-03-01T12:30:00.5Z"), 1709296200.5);
  EXPECT_DOUBLE_EQ(t("2024-03-01T12:30:00.123456"), 1709296200.123456);
  EXPECT_DOUBLE_EQ(t("2024-03-01T12:30:00.123456789012345678901+02:00"), 1709289000.123456789);
  EXPECT_EQ(t("1970-01-01T00:00:00.000001"), 1e-6);
  // Before 1970.
  EXPECT_EQ(t("1969-12-31T23:59:59"), -1.0);
  EXPECT_EQ(t("1969-12-31T23:59:59.75"), -0.25);
  EXPECT_EQ(t("1969-07-20T20:17:40Z"), -14182940.0);
  EXPECT_EQ(t("1900-01-01"), -2208988800.0);
  EXPECT_EQ(t("0001-01-01"), -62135596800.0);
  EXPECT_EQ(t("9999-12-31T23:59:59"), 253402300799.0);
  // Leap years of the Gregorian calendar.
  EXPECT_EQ(t("2000-02-29"), 951782400.0);
  EXPECT_EQ(t("2024-12-31"), 1735603200.0);
}

TEST(TableTime, ParseTimeRejects) {
  for (const char* bad :
       {"", "2024", "2024-3-1", "2024-03-1", "2024/03/01", "20240301", "+2024-03-01", " 2024-03-01", "2024-03-01 ",
        "2024-03-01x", "2024-03-01Z", "2024-03-01T", "2024-03-01T12", "2024-03-01T1:30", "2024-03-01T25:00",
        "2024-03-01T24:00", "2024-03-01T12:60", "2024-03-01T12:30:60", "2024-03-01T12:30:5", "2024-03-01T12:30:00.",
        "2024-03-01T12:30:00.5.5", "2024-03-01T12:30:00Zx", "2024-03-01T12:30:00+02", "2024-03-01T12:30:00+0200",
        "2024-03-01T12:30:00+24:00", "2024-03-01T12:30:00+02:60", "2024-03-01T12:30:00 Z", "2024-03-01T12.5",
        "2024-13-01", "2024-00-10", "2024-01-00", "2024-01-32", "2024-02-30", "2023-02-29", "1900-02-29",
        "2024-04-31", "2024-03-01T12:30:00abc"}) {
    double s = 42;
    EXPECT_FALSE(amortile::parse_time(bad, s)) << "'" << bad << "'";
    EXPECT_EQ(s, 42) << bad;
  }
}

TEST(TableTime, DateColumnsAreTimeColumns) {
  Table t = csv("when,n\n2024-02-29T12:30:00Z,1\n,2\nNA,3\n2024-02-29T12:30:00+02:00,4\n2024-02-29,5\nnan,6\n");
  const auto& w = t.column("when");
  EXPECT_FALSE(w.categorical());
  EXPECT_TRUE(w.time);
  EXPECT_FALSE(t.column("n").time);
  ASSERT_EQ(w.values.size(), 6u);
  EXPECT_EQ(w.value(0), 1709209800.0);
  EXPECT_TRUE(is_nan(w.values[1]));
  EXPECT_TRUE(is_nan(w.values[2]));
  EXPECT_EQ(w.value(3), 1709209800.0 - 7200);
  EXPECT_EQ(w.value(4), 1709164800.0);
  EXPECT_TRUE(is_nan(w.values[5]));
  EXPECT_TRUE(w.exact);
  EXPECT_TRUE(t.warnings.empty());
  // Before 1970, and far apart (offsets not exact, the nearest float32 then).
  Table old = csv("d\n1969-12-31T23:59:59\n1900-01-01\n");
  EXPECT_TRUE(old.column("d").time);
  EXPECT_NEAR(old.column("d").value(0), -1.0, 1e-7 * 2208988800.0);
  EXPECT_NEAR(old.column("d").value(1), -2208988800.0, 1e-7 * 2208988800.0);
}

TEST(TableTime, InvalidOrMixedDatesAreStrings) {
  Table t = csv("d\n2024-02-28\n2024-02-30\n2024-03-01\n");   // no 30 February
  const auto& d = t.column("d");
  ASSERT_TRUE(d.categorical());
  EXPECT_FALSE(d.time);
  EXPECT_EQ(d.categories, (std::vector<std::string>{"2024-02-28", "2024-02-30", "2024-03-01"}));
  // Numbers and dates together: strings, whichever comes first.
  for (const char* text : {"m\n1\n2024-03-01\n", "m\n2024-03-01\n1\n", "m\n2024-03-01\n1e50\n", "m\n2024-03-01\ninf\n"}) {
    Table m = csv(text);
    EXPECT_TRUE(m.column("m").categorical()) << text;
    EXPECT_FALSE(m.column("m").time) << text;
    EXPECT_EQ(m.column("m").categories.size(), 2u) << text;
  }
}

TEST(TableTime, TimeColumnKeepsWholeSeconds) {
  // Random times in whole seconds over six months of 2024, written out through std::chrono (not the
  // parser's arithmetic): every value comes back exactly, though float32 holds only 2^24.
  namespace ch = std::chrono;
  const double jan1 = 1704067200.0;  // 2024-01-01T00:00:00Z
  std::mt19937 rng(7);
  std::vector<double> expect;
  std::string text = "t\n";
  for (int i = 0; i < 2000; ++i) {
    const long long s = (long long)(rng() % (182u * 86400u));
    const ch::sys_seconds when{ch::seconds{(long long)jan1 + s}};
    const ch::sys_days day = ch::floor<ch::days>(when);
    const ch::year_month_day ymd{day};
    const ch::hh_mm_ss hms{when - day};
    char buf[64];
    std::snprintf(buf, sizeof buf, "%04d-%02u-%02u%c%02d:%02d:%02d%s\n", int(ymd.year()), unsigned(ymd.month()),
                  unsigned(ymd.day()), i % 2 ? 'T' : ' ', int(hms.hours().count()), int(hms.minutes().count()),
                  int(hms.seconds().count()), i % 3 ? "Z" : "");
    text += buf;
    expect.push_back(jan1 + double(s));
  }
  Table t = csv(text);
  const auto& c = t.column("t");
  ASSERT_TRUE(c.time);
  EXPECT_TRUE(c.exact);
  EXPECT_NE(c.origin, 0.0);
  for (std::size_t r = 0; r < expect.size(); ++r) ASSERT_EQ(c.value(r), expect[r]) << r;

  // Dates alone over the whole year (whole days) are exact too.
  std::string days = "d\n";
  std::vector<double> day_expect;
  for (int k = 0; k < 366; k += 5) {
    const ch::year_month_day ymd{ch::sys_days{ch::days{19723 + k}}};   // 19723: 2024-01-01
    char buf[32];
    std::snprintf(buf, sizeof buf, "%04d-%02u-%02u\n", int(ymd.year()), unsigned(ymd.month()), unsigned(ymd.day()));
    days += buf;
    day_expect.push_back(jan1 + 86400.0 * k);
  }
  Table d = csv(days);
  ASSERT_TRUE(d.column("d").time);
  EXPECT_TRUE(d.column("d").exact);
  for (std::size_t r = 0; r < day_expect.size(); ++r) EXPECT_EQ(d.column("d").value(r), day_expect[r]) << r;
}

TEST(TableCsv, NumberFastPathMatchesFromChars) {
  // Plain decimals of up to 15 digits take a fast path: the same double as std::from_chars.
  std::mt19937_64 rng(3);
  std::vector<std::string> texts = {"-0", "+5", "0", "007", "1.", ".5", "-.5", "123456789012345", "1234567890123456",
                                    "0.000000000000001", "9.99999999999999", "-999999999999999", "+0.1"};
  for (int i = 0; i < 5000; ++i) {
    std::string s = i % 2 ? "-" : "";
    const int digits = 1 + int(rng() % 17), point = int(rng() % (digits + 1));
    for (int d = 0; d < digits; ++d) {
      if (d == point && d) s += '.';
      s += char('0' + rng() % 10);
    }
    texts.push_back(s);
  }
  std::string text = "v\n";
  for (const std::string& s : texts) text += s + "\n";
  Table t = csv(text);
  const auto& v = t.column("v");
  ASSERT_FALSE(v.categorical());
  ASSERT_EQ(v.values.size(), texts.size());
  EXPECT_EQ(v.origin, 0.0);
  for (std::size_t r = 0; r < texts.size(); ++r) {
    const char* b = texts[r].data() + (texts[r][0] == '+');
    double ref = 0;
    std::from_chars(b, texts[r].data() + texts[r].size(), ref);
    EXPECT_EQ(std::bit_cast<std::uint32_t>(v.values[r]), std::bit_cast<std::uint32_t>(float(ref))) << texts[r];
  }
}

// ---------------------------------------------------------------------------------------------
// NPY, built byte by byte

std::string npy(const std::string& dict, const std::string& data, int major = 1) {
  std::string header = dict;
  const std::size_t prefix = major == 1 ? 10 : 12;
  while ((prefix + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string out = "\x93NUMPY";
  out += char(major);
  out += char(0);
  const std::size_t n = header.size();
  out += char(n & 0xff);
  out += char((n >> 8) & 0xff);
  if (major != 1) {
    out += char((n >> 16) & 0xff);
    out += char((n >> 24) & 0xff);
  }
  return out + header + data;
}

template <class T>
std::string le_bytes(const std::vector<T>& values) {
  std::string out;
  for (T v : values) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (std::endian::native == std::endian::big) std::reverse(b, b + sizeof(T));
    out.append(reinterpret_cast<const char*>(b), sizeof(T));
  }
  return out;
}

template <class T>
std::string le_bytes(std::initializer_list<T> values) {
  return le_bytes(std::vector<T>(values));
}

Table parse_npy(const std::string& bytes, const std::string& name = "a.npy") {
  return amortile::parse_npy(bytes.data(), bytes.size(), name);
}

TEST(TableNpy, Float32TwoDimensional) {
  std::string b = npy("{'descr': '<f4', 'fortran_order': False, 'shape': (3, 2), }",
                      le_bytes<float>({1.5f, -2.0f, 3.0f, 4.25f, 5.0f, 6.0f}));
  Table t = parse_npy(b);
  EXPECT_EQ(t.source, "a.npy");
  ASSERT_EQ(t.rows, 3u);
  ASSERT_EQ(t.columns.size(), 2u);
  EXPECT_EQ(t.columns[0].name, "c0");
  EXPECT_EQ(t.columns[1].name, "c1");
  EXPECT_EQ(t.columns[0].values, (std::vector<float>{1.5f, 3.0f, 5.0f}));
  EXPECT_EQ(t.columns[1].values, (std::vector<float>{-2.0f, 4.25f, 6.0f}));
  EXPECT_FALSE(t.columns[0].categorical());
}

TEST(TableNpy, Float64OneDimensionalIsOneColumn) {
  std::string b = npy("{'descr': '<f8', 'fortran_order': False, 'shape': (4,), }",
                      le_bytes<double>({0.5, 1e10, -7.0, 0.1}));
  Table t = parse_npy(b);
  ASSERT_EQ(t.rows, 4u);
  ASSERT_EQ(t.columns.size(), 1u);
  EXPECT_EQ(t.columns[0].name, "c0");
  EXPECT_EQ(t.columns[0].values, (std::vector<float>{0.5f, 1e10f, -7.0f, float(0.1)}));
}

TEST(TableNpy, Int32AndVersion2Header) {
  std::string data = le_bytes<std::int32_t>({-1, 2, 2147483647, 0});
  for (int major : {1, 2, 3}) {
    Table t = parse_npy(npy("{'descr': '<i4', 'fortran_order': False, 'shape': (2, 2)}", data, major));
    ASSERT_EQ(t.rows, 2u) << major;
    EXPECT_EQ(t.columns[0].values, (std::vector<float>{-1.0f, 2147483647.0f})) << major;
    EXPECT_EQ(t.columns[1].values, (std::vector<float>{2.0f, 0.0f})) << major;
  }
}

TEST(TableNpy, SmallIntegerAndBoolTypes) {
  Table u = parse_npy(npy("{'descr': '|u1', 'fortran_order': False, 'shape': (3,)}", std::string("\x00\x7f\xff", 3)));
  EXPECT_EQ(u.columns[0].values, (std::vector<float>{0, 127, 255}));
  Table i = parse_npy(npy("{'descr': '|i1', 'fortran_order': False, 'shape': (2,)}", std::string("\xff\x05", 2)));
  EXPECT_EQ(i.columns[0].values, (std::vector<float>{-1, 5}));
  Table b = parse_npy(npy("{'descr': '|b1', 'fortran_order': False, 'shape': (3,)}", std::string("\x01\x00\x01", 3)));
  EXPECT_EQ(b.columns[0].values, (std::vector<float>{1, 0, 1}));
  Table u2 = parse_npy(npy("{'descr': '<u2', 'fortran_order': False, 'shape': (2,)}", le_bytes<std::uint16_t>({65535, 1})));
  EXPECT_EQ(u2.columns[0].values, (std::vector<float>{65535, 1}));
  Table i8 = parse_npy(npy("{'descr': '<i8', 'fortran_order': False, 'shape': (1, 2)}", le_bytes<std::int64_t>({-5, 1LL << 40})));
  EXPECT_EQ(i8.columns[0].values, (std::vector<float>{-5}));
  EXPECT_EQ(i8.columns[1].values, (std::vector<float>{float(1LL << 40)}));
}

TEST(TableNpy, FortranOrder) {
  // The 2 x 3 matrix [[1, 2, 3], [4, 5, 6]] stored column by column.
  std::string b = npy("{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }",
                      le_bytes<float>({1, 4, 2, 5, 3, 6}));
  Table t = parse_npy(b);
  ASSERT_EQ(t.rows, 2u);
  ASSERT_EQ(t.columns.size(), 3u);
  EXPECT_EQ(t.columns[0].values, (std::vector<float>{1, 4}));
  EXPECT_EQ(t.columns[1].values, (std::vector<float>{2, 5}));
  EXPECT_EQ(t.columns[2].values, (std::vector<float>{3, 6}));
}

TEST(TableNpy, Truncated) {
  std::string b = npy("{'descr': '<f4', 'fortran_order': False, 'shape': (3, 2), }",
                      le_bytes<float>({1, 2, 3, 4, 5}));  // one value short
  expect_input_error([&] { parse_npy(b, "short.npy"); }, {"short.npy", "truncated"});
  // The header itself cut short.
  std::string h = npy("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }", le_bytes<float>({1}));
  expect_input_error([&] { parse_npy(h.substr(0, 40), "cut.npy"); }, {"cut.npy", "truncated"});
}

TEST(TableNpy, BadMagicAndHeader) {
  expect_input_error([] { parse_npy(std::string("PK\x03\x04 not numpy at all"), "zip.npy"); }, {"zip.npy", "magic"});
  expect_input_error([] { parse_npy(std::string(), "empty.npy"); }, {"empty.npy"});
  expect_input_error(
      [] { parse_npy(npy("{'descr': '<f4', 'fortran_order': False}", le_bytes<float>({1})), "noshape.npy"); },
      {"noshape.npy", "header"});
  expect_input_error(
      [] { parse_npy(npy("not a dict", ""), "garbage.npy"); }, {"garbage.npy", "header"});
  expect_input_error(
      [] { parse_npy(npy("{'descr': '<f4', 'fortran_order': maybe, 'shape': (1,)}", le_bytes<float>({1})), "b.npy"); },
      {"b.npy", "fortran_order"});
  expect_input_error(
      [] { parse_npy(npy("{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1, 1)}", le_bytes<float>({1})), "3d.npy"); },
      {"3d.npy", "3 dimensions"});
}

TEST(TableNpy, UnsupportedDtypes) {
  expect_input_error(
      [] { parse_npy(npy("{'descr': '>f4', 'fortran_order': False, 'shape': (1,)}", std::string(4, '\0')), "be.npy"); },
      {"be.npy", "'>f4'", "big-endian"});
  expect_input_error(
      [] { parse_npy(npy("{'descr': '<c8', 'fortran_order': False, 'shape': (1,)}", std::string(8, '\0')), "c.npy"); },
      {"c.npy", "'<c8'"});
  expect_input_error(
      [] { parse_npy(npy("{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (1,)}", std::string(4, '\0'))); },
      {"structured"});
}

TEST(TableNpy, LoadFromFile) {
  std::string path = write_file("m.npy", npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 1), }",
                                             le_bytes<float>({8.0f, 9.0f})));
  Table t = amortile::load_table(path);
  EXPECT_EQ(t.source, path);
  const auto& c = t.columns.at(0);
  EXPECT_EQ(std::vector<float>(c.data(), c.data() + c.size()), (std::vector<float>{8, 9}));
}

// Columns whose float32 offsets are inexact keep their values as read (Column::doubles), from an NPY
// file (both orders, read in blocks from its mapping) and from CSV text; exact columns keep none.
TEST(TableNpy, InexactColumnsKeepTheirDoubles) {
  const std::size_t rows = 70001;   // more than one block of 2^16 rows
  std::vector<double> data(rows * 2);
  std::mt19937_64 rng(3);
  for (std::size_t r = 0; r < rows; ++r) {
    data[r * 2] = 1700000000.0 + std::uniform_real_distribution<double>(0, 86400)(rng);   // inexact
    data[r * 2 + 1] = double(r % 1000);                                                  // exact
  }
  for (bool fortran : {false, true}) {
    std::vector<double> bytes(rows * 2);
    for (std::size_t r = 0; r < rows; ++r)
      for (std::size_t c = 0; c < 2; ++c) bytes[fortran ? c * rows + r : r * 2 + c] = data[r * 2 + c];
    const std::string header = std::string("{'descr': '<f8', 'fortran_order': ") + (fortran ? "True" : "False") +
                               ", 'shape': (" + std::to_string(rows) + ", 2), }";
    const Table t = amortile::load_table(write_file(fortran ? "f.npy" : "c.npy", npy(header, le_bytes<double>(bytes))));
    const amortile::Column& a = t.columns.at(0);
    ASSERT_FALSE(a.exact);
    ASSERT_TRUE(a.doubles);
    ASSERT_EQ(a.doubles.n, rows);
    for (std::size_t r = 0; r < rows; r += 997) ASSERT_EQ(a.read_value(r), data[r * 2]) << r;
    EXPECT_EQ(a.read_value(rows - 1), data[(rows - 1) * 2]);
    EXPECT_NE(a.value(5), data[10]);   // the offsets alone do not hold it
    EXPECT_TRUE(t.columns.at(1).exact);
    EXPECT_FALSE(t.columns.at(1).doubles);
  }
  const std::string csv = "t,k\n1700000000.123456,1\n1700086399.000001,2\n";
  const Table c = amortile::parse_csv(csv.data(), csv.size(), "t.csv");
  ASSERT_TRUE(c.column("t").doubles);
  EXPECT_EQ(c.column("t").read_value(0), 1700000000.123456);
  EXPECT_EQ(c.column("t").read_value(1), 1700086399.000001);
  EXPECT_FALSE(c.column("k").doubles);
}


// ---------------------------------------------------------------------------------------------
// Files and gzip

TEST(TableLoad, CsvFile) {
  std::string path = write_file("plain.csv", "a,s\n1,x\n2,y\n");
  Table t = amortile::load_table(path);
  EXPECT_EQ(t.source, path);
  EXPECT_EQ(t.rows, 2u);
  EXPECT_EQ(t.column("s").categories, (std::vector<std::string>{"x", "y"}));
}

TEST(TableLoad, GzipFile) {
  std::string text = "a,s\n";
  for (int i = 0; i < 5000; ++i) text += std::to_string(i) + ",k" + std::to_string(i % 7) + "\n";
  for (const char* name : {"data.csv.gz", "data.gz"}) {
    std::string path = write_gz(name, text);
    Table t = amortile::load_table(path);
    ASSERT_EQ(t.rows, 5000u) << name;
    EXPECT_EQ(t.column("a").values[4321], 4321.0f);
    EXPECT_EQ(t.column("s").categories.size(), 7u);
    EXPECT_EQ(t.column("s").values[4321], float(4321 % 7));
  }
}

TEST(TableLoad, ConcatenatedGzipMembers) {
  std::string first = read_bytes(write_gz("m1.gz", "a,b\n1,2\n"));
  std::string second = read_bytes(write_gz("m2.gz", "3,4\n5,6\n"));
  std::string path = write_file("both.csv.gz", first + second);
  Table t = amortile::load_table(path);
  ASSERT_EQ(t.rows, 3u);
  EXPECT_EQ(t.column("a").values, (std::vector<float>{1, 3, 5}));
  EXPECT_EQ(t.column("b").values, (std::vector<float>{2, 4, 6}));
}

TEST(TableLoad, TruncatedGzip) {
  std::string text = "a,b\n";
  std::mt19937 rng(7);
  for (int i = 0; i < 20000; ++i) text += std::to_string(rng() % 100000) + "," + std::to_string(rng()) + "\n";
  std::string full = read_bytes(write_gz("full.csv.gz", text));
  ASSERT_GT(full.size(), 1000u);
  std::string path = write_file("cut.csv.gz", full.substr(0, full.size() / 2));
  expect_input_error([&] { amortile::load_table(path); }, {path, "truncated"});
  // Missing only the trailer (checksum and size) is still truncated.
  std::string path2 = write_file("cut2.csv.gz", full.substr(0, full.size() - 4));
  expect_input_error([&] { amortile::load_table(path2); }, {path2, "truncated"});
}

TEST(TableLoad, CorruptGzip) {
  std::string full = read_bytes(write_gz("ok.csv.gz", "a\n1\n2\n3\n"));
  full[full.size() - 8] = char(full[full.size() - 8] ^ 0x5a);  // the CRC-32 of the data
  std::string path = write_file("crc.csv.gz", full);
  expect_input_error([&] { amortile::load_table(path); }, {path, "corrupt"});
  std::string plain = write_file("plain.csv.gz", "a\n1\n");
  expect_input_error([&] { amortile::load_table(plain); }, {plain, "gzip"});
  std::string empty = write_file("empty.gz", "");
  expect_input_error([&] { amortile::load_table(empty); }, {empty, "truncated"});
}

TEST(TableLoad, MissingFileAndUnknownExtension) {
  std::string missing = (temp_dir() / "does-not-exist.csv").string();
  expect_input_error([&] { amortile::load_table(missing); },
                     {"cannot open '" + missing + "': " + std::strerror(ENOENT)});
  std::string txt = write_file("table.txt", "a\n1\n");
  expect_input_error([&] { amortile::load_table(txt); }, {txt, ".csv", ".csv.gz", ".npy"});
  // A folder named like a CSV file.
  fs::create_directories(temp_dir() / "folder.csv");
  expect_input_error([&] { amortile::load_table((temp_dir() / "folder.csv").string()); }, {"folder.csv"});
}

TEST(TableLoad, ErrorsNameTheFile) {
  std::string path = write_file("bad.csv", "a,b\n1,2\n3\n");
  expect_input_error([&] { amortile::load_table(path); }, {path + ":3: expected 2 fields, found 1"});
}

// ---------------------------------------------------------------------------------------------
// Real data

TEST(TableData, Iris) {
  const std::string path = AMORTILE_SOURCE_DIR "/data/iris.csv";
  Table t = amortile::load_table(path);
  ASSERT_EQ(t.rows, 150u);
  ASSERT_EQ(t.columns.size(), 5u);
  const std::vector<std::string> names = {"sepal_length", "sepal_width", "petal_length", "petal_width", "species"};
  for (std::size_t c = 0; c < 5; ++c) EXPECT_EQ(t.columns[c].name, names[c]);
  const auto& species = t.column("species");
  EXPECT_EQ(species.categories, (std::vector<std::string>{"setosa", "versicolor", "virginica"}));
  EXPECT_EQ(t.columns[0].values[0], 5.1f);
  EXPECT_EQ(t.columns[1].values[0], 3.5f);
  EXPECT_EQ(t.columns[2].values[0], 1.4f);
  EXPECT_EQ(t.columns[3].values[0], 0.2f);
  EXPECT_EQ(species.values[0], 0.0f);

  // An independent reading of the same text: split lines on commas.
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  double sums[4] = {0, 0, 0, 0};
  int counts[3] = {0, 0, 0};
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::string field;
    for (int c = 0; c < 4; ++c) {
      std::getline(ss, field, ',');
      sums[c] += std::stod(field);
    }
    std::getline(ss, field, ',');
    if (field == "setosa") ++counts[0];
    if (field == "versicolor") ++counts[1];
    if (field == "virginica") ++counts[2];
    ++rows;
  }
  EXPECT_EQ(rows, 150u);
  for (int c = 0; c < 4; ++c) {
    double sum = 0;
    for (float v : t.columns[c].values) sum += v;
    EXPECT_NEAR(sum, sums[c], 1e-3) << names[c];
  }
  int code_counts[3] = {0, 0, 0};
  for (float v : species.values) {
    ASSERT_TRUE(v == 0.0f || v == 1.0f || v == 2.0f);
    ++code_counts[int(v)];
  }
  for (int k = 0; k < 3; ++k) EXPECT_EQ(code_counts[k], counts[k]);
}

TEST(TableData, Flights100k) {
  Table t = amortile::load_table(AMORTILE_SOURCE_DIR "/data/flights-100k.csv");
  ASSERT_EQ(t.rows, 100000u);
  ASSERT_EQ(t.columns.size(), 6u);
  for (const char* n : {"day", "hour", "delay", "distance"}) EXPECT_FALSE(t.column(n).categorical()) << n;
  for (const char* n : {"origin", "destination"}) {
    const auto& c = t.column(n);
    ASSERT_TRUE(c.categorical()) << n;
    EXPECT_TRUE(std::is_sorted(c.categories.begin(), c.categories.end()));
    EXPECT_TRUE(std::adjacent_find(c.categories.begin(), c.categories.end()) == c.categories.end());
  }
  // The first data row: 0,0.2,43,1524,LAS,MKE.
  EXPECT_EQ(t.column("hour").values[0], 0.2f);
  EXPECT_EQ(t.column("distance").values[0], 1524.0f);
  const auto& origin = t.column("origin");
  EXPECT_EQ(origin.categories.at(std::size_t(origin.values[0])), "LAS");
  const auto& dest = t.column("destination");
  EXPECT_EQ(dest.categories.at(std::size_t(dest.values[0])), "MKE");
}

}  // namespace

// Parts of a CSV read apart (an MPI rank's share, host/table.h parse_csv_part): cut at every byte of
// the body, moved to the next record start by counting quotes, the two parts hold the whole file's
// rows, with the whole's values once they take its column types and origins, and the lines of
// messages are the file's.
TEST(TableCsvParts, CutAtEveryByteTheTwoPartsAreTheWhole) {
  const std::string text =
      "x,label,t,w\n"
      "1.5,\"two\nlines, and \"\"quotes\"\"\",2024-01-01,1700000000.25\n"
      "\n"
      "nan,plain,2024-01-02T10:00:00Z,1700000100.5\r\n"
      ",\"\",,1700000200.75\n"
      "-3,\"a,b\",2024-01-03,\n"
      "4.25,z,2024-01-04,1700000300\n";
  const std::string src = "parts.csv";
  const amortile::Table whole = amortile::parse_csv(text.data(), text.size(), src);
  const amortile::CsvHeader h = amortile::read_csv_header(text.data(), text.size(), src);
  amortile::PartAgreement agreed;
  for (const auto& c : whole.columns) {
    agreed.text.push_back(c.seen.text);
    agreed.origins.push_back(c.origin);
  }
  for (std::size_t cut = h.body; cut <= text.size(); ++cut) {
    const bool in_quotes = std::count(text.begin() + (long)h.body, text.begin() + (long)cut, '"') % 2 == 1;
    const std::size_t s = amortile::csv_record_start(text.data(), text.size(), cut, in_quotes);
    const std::size_t line = h.body_line + (std::size_t)std::count(text.begin() + (long)h.body, text.begin() + (long)s, '\n');
    const amortile::Table a = amortile::parse_csv_part(text.data(), text.size(), src, {}, h.body, s, h.body_line, agreed);
    const amortile::Table b = amortile::parse_csv_part(text.data(), text.size(), src, {}, s, text.size(), line, agreed);
    ASSERT_EQ(a.rows + b.rows, whole.rows) << "cut at " << cut;
    for (std::size_t c = 0; c < whole.columns.size(); ++c) {
      for (std::size_t r = 0; r < whole.rows; ++r) {
        const float v = r < a.rows ? a.columns[c].values[r] : b.columns[c].values[r - a.rows];
        const float w = whole.columns[c].values[r];
        if (c == 1) continue;   // the label's codes are each part's own until recode_categories
        ASSERT_TRUE(v == w || (v != v && w != w)) << "cut at " << cut << ", column " << c << ", row " << r;
      }
    }
  }
  // The labels: every part's categories together, recoded, are the whole's codes.
  const std::size_t cut = text.find("nan,");
  amortile::Table a = amortile::parse_csv_part(text.data(), text.size(), src, {}, h.body, cut, h.body_line, agreed);
  amortile::Table b = amortile::parse_csv_part(text.data(), text.size(), src, {}, cut, text.size(), 5, agreed);
  amortile::recode_categories(a.columns[1], whole.columns[1].categories);
  amortile::recode_categories(b.columns[1], whole.columns[1].categories);
  std::vector<float> joined = a.columns[1].values;
  joined.insert(joined.end(), b.columns[1].values.begin(), b.columns[1].values.end());
  ASSERT_EQ(joined.size(), whole.columns[1].values.size());
  for (std::size_t r = 0; r < joined.size(); ++r) {
    const float w = whole.columns[1].values[r];
    EXPECT_TRUE(joined[r] == w || (joined[r] != joined[r] && w != w)) << "row " << r;
  }
  // A bad record in the second part names its line in the file.
  const std::string bad = text + "1,2\n";
  try {
    amortile::parse_csv_part(bad.data(), bad.size(), src, {}, cut, bad.size(), 5, agreed);
    FAIL() << "no error";
  } catch (const amortile::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("parts.csv:9: expected 4 fields, found 2"), std::string::npos) << e.what();
  }
}

TEST(TableCsvParts, AQuoteInsideAnUnquotedFieldStopsACut) {
  const std::string text = "x,size\n1,5\"\n2,6\n3,7\n";
  const amortile::CsvHeader h = amortile::read_csv_header(text.data(), text.size(), "inch.csv");
  EXPECT_EQ(amortile::parse_csv_part(text.data(), text.size(), "inch.csv", {}, h.body, text.size(), 2).rows, 3u);
  try {
    amortile::parse_csv_part(text.data(), text.size(), "inch.csv", {}, h.body, text.find("3,"), 2);
    FAIL() << "no error";
  } catch (const amortile::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("inch.csv: lines 2-4 hold a quote inside an unquoted field"), std::string::npos)
        << e.what();
  }
}

TEST(TableNpyParts, RowRangesAreTheWholesRows) {
  // A 2-D float64 array in Fortran order, written by hand: 5 rows, 2 columns.
  std::string header = "{'descr': '<f8', 'fortran_order': True, 'shape': (5, 2), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::string npy = std::string("\x93NUMPY\x01\x00", 8);
  npy += char(header.size() & 0xff);
  npy += char(header.size() >> 8);
  npy += header;
  const double v[10] = {1e6 + 0.1, 1e6 + 0.2, 1e6 + 0.3, 1e6 + 0.4, 1e6 + 0.5, 1, 2, NAN, 4, 5};
  npy.append(reinterpret_cast<const char*>(v), sizeof v);
  const amortile::Table whole = amortile::parse_npy(npy.data(), npy.size(), "f.npy");
  EXPECT_EQ(amortile::npy_rows(npy.data(), npy.size(), "f.npy"), 5u);
  amortile::PartAgreement agreed;
  for (const auto& c : whole.columns) agreed.origins.push_back(c.origin);
  const amortile::Table part = amortile::parse_npy_part(npy.data(), npy.size(), "f.npy", 2, 4, agreed);
  ASSERT_EQ(part.rows, 2u);
  for (std::size_t c = 0; c < 2; ++c) {
    EXPECT_EQ(part.columns[c].origin, whole.columns[c].origin);
    for (std::size_t r = 0; r < 2; ++r) {
      const float a = part.columns[c].values[r], b = whole.columns[c].values[r + 2];
      EXPECT_TRUE(a == b || (a != a && b != b));
    }
  }
  EXPECT_EQ(amortile::parse_npy_part(npy.data(), npy.size(), "f.npy", 5, 9).rows, 0u);
}

namespace {
// Every column of two tables the same: names, values (bits, NaN as NaN), origins, categories, flags.
void expect_same_table(const amortile::Table& got, const amortile::Table& want, const std::string& what) {
  ASSERT_EQ(got.rows, want.rows) << what;
  ASSERT_EQ(got.columns.size(), want.columns.size()) << what;
  EXPECT_EQ(got.skipped_rows, want.skipped_rows) << what;
  for (std::size_t c = 0; c < want.columns.size(); ++c) {
    const amortile::Column &g = got.columns[c], &w = want.columns[c];
    EXPECT_EQ(g.name, w.name) << what;
    EXPECT_EQ(g.categories, w.categories) << what << ", column " << w.name;
    EXPECT_EQ(g.origin, w.origin) << what << ", column " << w.name;
    EXPECT_EQ(g.exact, w.exact) << what << ", column " << w.name;
    EXPECT_EQ(g.time, w.time) << what << ", column " << w.name;
    ASSERT_EQ(g.size(), w.size()) << what;
    for (std::size_t r = 0; r < w.size(); ++r) {
      const float a = g.data()[r], b = w.data()[r];
      ASSERT_TRUE(std::bit_cast<std::uint32_t>(a) == std::bit_cast<std::uint32_t>(b) || (a != a && b != b))
          << what << ", column " << w.name << ", row " << r << ": " << a << " against " << b;
    }
  }
}
}  // namespace

// A --data pattern of files (host/parts.h): the rows of every file, in order, are the table one file
// of them all reads, at every way of cutting the rows into 2 and 3 files (one of them header-only),
// with columns whose type, origin and categories only the whole decides.
TEST(TableFiles, FilesOfAPatternAreTheTableOfTheirRows) {
  const std::string header = "x,mixed,when,big,label\n";
  const std::vector<std::string> rows = {
      // big: float32 values in the first rows alone (origin 0), not in the whole
      "1.5,3,2024-01-01,1700000000,b\n", "2,4,2024-01-02T10:00:00Z,1700000128,a\n",
      "nan,5,2024-01-03,1700000256,\"c, d\"\n",
      "-3,many,2024-01-04,1700000000.25,b\n", "4.25,7,,1700000100,\n",   "5,8,12,1700000200.5,e\n"};
  const auto dir = test_files::scratch_dir("amortile-files-");
  std::string all = header;
  for (const std::string& r : rows) all += r;
  {
    std::ofstream(dir / "whole.csv") << all;
  }
  const amortile::Table whole = amortile::load_table((dir / "whole.csv").string());
  ASSERT_TRUE(whole.columns[1].categorical());   // "many" makes it text, in the whole only
  ASSERT_TRUE(whole.columns[2].categorical());   // dates and a number: text
  ASSERT_NE(whole.columns[3].origin, 0.0);       // the whole range chooses the origin
  for (std::size_t i = 0; i <= rows.size(); ++i) {
    for (std::size_t j = i; j <= rows.size(); ++j) {
      std::vector<std::string> paths;
      for (auto [b, e] : {std::pair{std::size_t(0), i}, {i, j}, {j, rows.size()}}) {
        const auto p = dir / ("part" + std::to_string(paths.size()) + ".csv");
        std::ofstream f(p);
        f << header;
        for (std::size_t k = b; k < e; ++k) f << rows[k];
        paths.push_back(p.string());
      }
      const std::string what = "files of rows [0," + std::to_string(i) + "), [" + std::to_string(i) + "," +
                               std::to_string(j) + "), [" + std::to_string(j) + ",6)";
      expect_same_table(amortile::load_files(paths, "parts"), whole, what);
      expect_same_table(amortile::load_data((dir / "part*.csv").string()), whole, what + " (pattern)");
    }
  }
  std::filesystem::remove_all(dir);
}

TEST(TableFiles, APatternOfNoFileOrFilesOfOtherColumnsIsAnError) {
  const auto dir = test_files::scratch_dir("amortile-files-bad-");
  std::ofstream(dir / "a.csv") << "x,y\n1,2\n";
  std::ofstream(dir / "b.csv") << "x,z\n3,4\n";
  try {
    amortile::load_data((dir / "*.csv").string());
    FAIL() << "no error";
  } catch (const amortile::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("b.csv' has the columns x,z but '"), std::string::npos) << m;
    EXPECT_NE(m.find("a.csv' has x,y"), std::string::npos) << m;
  }
  try {
    amortile::load_data((dir / "none-*.csv").string());
    FAIL() << "no error";
  } catch (const amortile::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("none-*.csv' matches no file"), std::string::npos) << e.what();
  }
  // A path with pattern characters that names a file is that file.
  std::ofstream(dir / "odd[1].csv") << "x,y\n5,6\n";
  EXPECT_EQ(amortile::load_data((dir / "odd[1].csv").string()).rows, 1u);
  std::filesystem::remove_all(dir);
}

// load_table reads an NPY file from its mapping in blocks of rows, into packed columns: the table
// parse_npy makes of the same bytes in memory, bit for bit (values, origins, exactness, what it
// saw), for each dtype and both orders, with more rows than a block and a large offset column.
TEST(TableNpyFile, LoadFromFileInBlocksIsTheParsersTable) {
  const std::size_t rows = 150001, cols = 3;
  std::mt19937_64 rng(5);
  std::vector<double> v(rows * cols);
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::size_t c = i % cols;
    v[i] = c == 0 ? std::normal_distribution<double>(0, 3)(rng) : c == 1 ? 1.7e9 + (double)(i / cols) * 0.37 : (double)(rng() % 1000);
  }
  v[7 * cols + 1] = NAN;
  auto check = [&](const std::string& descr, const std::string& body, bool fortran) {
    const std::string bytes = npy("{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
                                  ", 'shape': (" + std::to_string(rows) + ", " + std::to_string(cols) + "), }", body);
    const std::string path = write_file("blocks.npy", bytes);
    const Table got = amortile::load_table(path), want = amortile::parse_npy(bytes.data(), bytes.size(), path);
    expect_same_table(got, want, descr + (fortran ? " fortran" : " C"));
    for (std::size_t c = 0; c < cols; ++c) {
      EXPECT_EQ(got.columns[c].seen.lo, want.columns[c].seen.lo);
      EXPECT_EQ(got.columns[c].seen.hi, want.columns[c].seen.hi);
      EXPECT_EQ(got.columns[c].seen.all_float32, want.columns[c].seen.all_float32);
    }
    EXPECT_EQ(got.columns[1].data(), got.columns[0].data() + rows);   // packed as it is read
  };
  for (bool fortran : {false, true}) {
    std::vector<double> ordered(v.size());
    for (std::size_t r = 0; r < rows; ++r)
      for (std::size_t c = 0; c < cols; ++c) ordered[fortran ? c * rows + r : r * cols + c] = v[r * cols + c];
    check("<f8", le_bytes<double>(ordered), fortran);
    std::vector<float> f(ordered.begin(), ordered.end());
    check("<f4", le_bytes<float>(f), fortran);
    std::vector<std::int64_t> i64;
    for (double d : ordered) i64.push_back(d == d ? (std::int64_t)d : 0);
    check("<i8", le_bytes<std::int64_t>(i64), fortran);
    std::vector<std::uint16_t> u16;
    for (double d : ordered) u16.push_back(d == d ? (std::uint16_t)std::fabs(d) : 0);
    check("<u2", le_bytes<std::uint16_t>(u16), fortran);
  }
}

TEST(ScanValues, RangeInfinitiesAndInexactValuesEqualAPlainLoopAtEveryLengthAndMix) {
  // scan_values (the AVX2 clone where the CPU has it) against a loop of its definition: NaN skipped,
  // infinities flagged and left out of the range, a value not a float32 as it is, each as float32.
  std::mt19937_64 gen(3);
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t n : {0, 1, 3, 7, 8, 9, 31, 64, 1000, 4099}) {
    for (int mix = 0; mix < 8; ++mix) {
      std::vector<double> d(n);
      for (auto& v : d) v = (double)(std::int64_t)(gen() % 20001) - 10000.0;   // whole: float32 as they are
      if (n > 0) {
        if (mix & 1) d[gen() % n] += 0.1;                                       // one inexact value
        if (mix & 2) for (std::size_t k = 0; k < 1 + n / 5; ++k) d[gen() % n] = nan;
        if (mix & 4) d[gen() % n] = (gen() & 1) ? inf : -inf;
      }
      std::vector<float> f(n);
      for (std::size_t i = 0; i < n; ++i) f[i] = (float)d[i];
      double lo = inf, hi = -inf;
      bool infinite = false, inexact = false;
      for (double v : d) {
        if (std::isinf(v)) infinite = true;
        if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
        if (v == v && (double)(float)v != v) inexact = true;
      }
      const std::string what = std::to_string(n) + " values, mix " + std::to_string(mix);
      std::vector<float> out(n, -1.0f);
      const amortile::ValueScan s = amortile::scan_values(d.data(), n, out.data());
      EXPECT_EQ(s.lo, lo) << what;
      EXPECT_EQ(s.hi, hi) << what;
      EXPECT_EQ(s.infinite, infinite) << what;
      EXPECT_EQ(s.inexact, inexact) << what;
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(std::bit_cast<std::uint32_t>(out[i]), std::bit_cast<std::uint32_t>(f[i])) << what << " at " << i;
      const amortile::ValueScan s2 = amortile::scan_values(d.data(), n, nullptr);
      EXPECT_TRUE(s2.lo == s.lo && s2.hi == s.hi && s2.inexact == s.inexact && s2.infinite == s.infinite) << what;
      // float32 values: never inexact; the same range of the floats.
      const amortile::ValueScan s3 = amortile::scan_values(f.data(), n, out.data());
      double flo = inf, fhi = -inf;
      for (float v : f)
        if (std::isfinite(v)) flo = std::min(flo, (double)v), fhi = std::max(fhi, (double)v);
      EXPECT_EQ(s3.lo, flo) << what;
      EXPECT_EQ(s3.hi, fhi) << what;
      EXPECT_EQ(s3.infinite, infinite) << what;
      EXPECT_FALSE(s3.inexact) << what;
    }
  }
}
