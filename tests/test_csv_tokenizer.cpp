// Tests of the incremental CSV tokenizer (orient/csv_tokenizer.hpp) and of the IMU CSV reader fed
// through it in chunks: the rows, line numbers and errors do not depend on where the input is cut.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "orient/csv.hpp"
#include "orient/csv_tokenizer.hpp"

namespace orient {
namespace {

/// What the tokenizer hands out for one line, copied.
struct Row {
  std::size_t number = 0;
  std::string text;
  std::vector<std::string> fields;
  bool terminated = true;
  bool operator==(const Row&) const = default;
};

/// Every row of `input` (blank and comment lines skipped), fed in chunks of `chunk` bytes
/// (0 = whole), or the error message of the first DataError ("" when none).
std::vector<Row> rowsOf(const std::string& input, std::size_t chunk, std::string* error = nullptr,
                        std::size_t max_line = CsvTokenizer::kDefaultMaxLine) {
  CsvTokenizer tok("in.csv", '\0', max_line);
  std::vector<Row> rows;
  std::vector<std::string_view> fields;
  CsvLine line;
  std::size_t pos = 0;
  try {
    for (;;) {
      const CsvTokenizer::Status s = tok.nextRow(line, fields);
      if (s == CsvTokenizer::Status::End) break;
      if (s == CsvTokenizer::Status::NeedInput) {
        if (pos == input.size()) {
          tok.finish();
          continue;
        }
        const std::size_t n = chunk == 0 ? input.size() : std::min(chunk, input.size() - pos);
        tok.feed(std::string_view(input).substr(pos, n));
        pos += n;
        continue;
      }
      Row r{line.number, std::string(line.text), {}, line.terminated};
      for (const auto f : fields) r.fields.emplace_back(f);
      rows.push_back(std::move(r));
    }
  } catch (const DataError& e) {
    if (error != nullptr) *error = e.what();
  }
  return rows;
}

const std::string kText =
    "\xEF\xBB\xBF# a comment before the header\r\n"
    "t;gx;\"gy\";gz\r\n"
    "\n"
    "   \t \n"
    "0;1.5; 2 ;3\r\n"
    "  # indented comment\n"
    "0.01;;\"4\";-5e-3\n"
    "0.02;7;8;9";  // no newline at the end

TEST(CsvTokenizer, RowsLineNumbersAndDelimiter) {
  const std::vector<Row> rows = rowsOf(kText, 0);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], (Row{2, "t;gx;\"gy\";gz", {"t", "gx", "\"gy\"", "gz"}, true}));
  EXPECT_EQ(rows[1], (Row{5, "0;1.5; 2 ;3", {"0", "1.5", " 2 ", "3"}, true}));
  EXPECT_EQ(rows[2], (Row{7, "0.01;;\"4\";-5e-3", {"0.01", "", "\"4\"", "-5e-3"}, true}));
  EXPECT_EQ(rows[3], (Row{8, "0.02;7;8;9", {"0.02", "7", "8", "9"}, false}));
  EXPECT_EQ(trimField(" \"gy\" ", ';'), "gy");
  EXPECT_EQ(trimField("\t2\t", ','), "2");
  EXPECT_EQ(trimField("\t2\t", '\t'), "\t2\t");
}

TEST(CsvTokenizer, ChunksOfOneSevenAnd4096BytesGiveTheSameRowsAsWhole) {
  // a larger input too, so that 4096-byte chunks cut lines and the buffer is compacted and grown
  std::string big = kText + "\n";
  for (int i = 0; i < 3000; ++i) big += std::to_string(i) + ";" + std::to_string(i * 0.5) + ";x;" + "\r\n";
  for (const std::string& input : {kText, big}) {
    const std::vector<Row> whole = rowsOf(input, 0);
    ASSERT_FALSE(whole.empty());
    for (const std::size_t chunk : {1u, 7u, 4096u})
      EXPECT_EQ(rowsOf(input, chunk), whole) << "chunk " << chunk;
  }
}

TEST(CsvTokenizer, LineTooLongNamesTheSameLineWhateverTheChunks) {
  const std::string input = "a,b\n1,2\n" + std::string(200, '7') + "\n3,4\n";
  std::string whole_error;
  const std::vector<Row> whole = rowsOf(input, 0, &whole_error, 64);
  EXPECT_EQ(whole.size(), 2u);
  EXPECT_NE(whole_error.find("in.csv:3: line longer than 64 bytes"), std::string::npos) << whole_error;
  for (const std::size_t chunk : {1u, 7u, 4096u}) {
    std::string error;
    EXPECT_EQ(rowsOf(input, chunk, &error, 64), whole);
    EXPECT_EQ(error, whole_error) << "chunk " << chunk;
  }
}

TEST(CsvTokenizer, UnreadHandsTheLineOutAgain) {
  CsvTokenizer tok("x", ',');
  tok.feed("# c\n1,2\n3,4\n");
  tok.finish();
  CsvLine line;
  std::vector<std::string_view> f;
  ASSERT_EQ(tok.nextRow(line, f), CsvTokenizer::Status::Line);
  EXPECT_EQ(line.number, 2u);
  tok.unread();
  EXPECT_EQ(tok.lineNumber(), 1u);
  ASSERT_EQ(tok.nextRow(line, f), CsvTokenizer::Status::Line);
  EXPECT_EQ(line.number, 2u);
  EXPECT_EQ(line.text, "1,2");
  ASSERT_EQ(tok.nextRow(line, f), CsvTokenizer::Status::Line);
  EXPECT_EQ(line.text, "3,4");
  EXPECT_EQ(tok.nextRow(line, f), CsvTokenizer::Status::End);
}

TEST(CsvTokenizer, DelimiterDetection) {
  EXPECT_EQ(detectDelimiter("a,b,c"), ',');
  EXPECT_EQ(detectDelimiter("a;b;c"), ';');
  EXPECT_EQ(detectDelimiter("a\tb\tc"), '\t');
  EXPECT_EQ(detectDelimiter("a;b,c"), ',');   // tie ',' / ';': ','
  EXPECT_EQ(detectDelimiter("a;b\tc"), ';');  // tie ';' / tab: ';'
  EXPECT_EQ(detectDelimiter("abc"), ',');
}

// ---- the IMU reader fed in chunks ---------------------------------------------------------------

/// A ReadFunction serving `text` in pieces of at most `chunk` bytes.
CsvImuReader::ReadFunction chunked(const std::string& text, std::size_t chunk) {
  auto pos = std::make_shared<std::size_t>(0);
  return [text, chunk, pos](char* dst, std::size_t n) {
    const std::size_t k = std::min({n, chunk, text.size() - *pos});
    std::memcpy(dst, text.data() + *pos, k);
    *pos += k;
    return k;
  };
}

/// Every sample of the reader `make()` returns as "line t gx ... mz has_mag" lines, then the lines
/// skipped, or "error: ..." for a DataError (from the header or a data line).
template <class Make>
std::string readAll(Make make) {
  std::ostringstream out;
  out.precision(17);
  try {
    CsvImuReader r = make();
    ImuSample s;
    while (r.next(s)) {
      out << r.line() << ' ' << s.t << ' ' << s.gyr_body.transpose() << ' ' << s.acc_body.transpose() << ' '
          << s.mag_body.transpose() << ' ' << s.has_mag << '\n';
    }
    out << "bad " << r.badLineCount() << '\n';
    for (const auto& b : r.badLines()) out << b.line << ": " << b.reason << '\n';
  } catch (const DataError& e) {
    out << "error: " << e.what() << '\n';
  }
  return out.str();
}

std::string readStream(const std::string& text, const CsvReadOptions& o) {
  std::istringstream in(text);
  return readAll([&] { return CsvImuReader(in, "in.csv", o); });
}

std::string readChunked(const std::string& text, std::size_t chunk, const CsvReadOptions& o = {}) {
  return readAll([&] { return CsvImuReader(chunked(text, chunk), "in.csv", o); });
}

const std::string kImu =
    "# recorded by a test\r\n"
    "t,gx,gy,gz,ax,ay,az,mx,my,mz\r\n"
    "0,0.1,0.2,0.3,0,0,9.81,20,0,-40\r\n"
    "\r\n"
    "0.01,0.1,0.2,0.3,0,0,9.81,,,\r\n"
    "0.02,0.1,0.2,0.3,0,0,9.81,21,1,-41\r\n";

TEST(CsvImuReaderChunks, SameSamplesAndLinesAsOneStream) {
  std::string text = kImu;
  for (int i = 3; i < 1500; ++i) text += std::to_string(i * 0.01) + ",0.1,-0.2,0.3,0.5,0,9.8,20,1,-40\n";
  const std::string whole = readStream(text, {});
  ASSERT_NE(whole.find("\n1503 "), std::string::npos) << whole.substr(0, 300);
  for (const std::size_t chunk : {1u, 7u, 4096u})
    EXPECT_EQ(readChunked(text, chunk), whole) << "chunk " << chunk;
}

TEST(CsvImuReaderChunks, SameErrorLineAndColumnAsOneStream) {
  const std::vector<std::string> bad{
      kImu + "0.03,0.1,oops,0.3,0,0,9.81,1,2,3\n",     // not a number: line 7, column 3
      kImu + "0.03,0.1,0.2,0.3,0,0,9.81,1,2\n",        // too few fields
      kImu + "0.03,0.1,0.2,0.3,0,0",                   // truncated last line
      kImu + "0.03,0.1,0.2\x01,0.3,0,0,9.81,1,2,3\n",  // a control byte
      "t,gx,gy,gz,ax,ay\n0,1,2,3,4,5\n",               // a missing column
  };
  for (const std::string& text : bad) {
    const std::string whole = readStream(text, {});
    ASSERT_NE(whole.find("error: in.csv:"), std::string::npos) << whole;
    for (const std::size_t chunk : {1u, 7u, 4096u})
      EXPECT_EQ(readChunked(text, chunk), whole) << "chunk " << chunk;
  }
  EXPECT_NE(readStream(bad[0], {}).find("in.csv:7: column 3 (gy): expected a number, found \"oops\""),
            std::string::npos);
}

TEST(CsvImuReaderChunks, SkippedLinesAndHeaderlessInputAlike) {
  CsvReadOptions skip;
  skip.on_bad_line = BadLinePolicy::Skip;
  const std::string text = kImu + "0.03,x,0.2,0.3,0,0,9.81,1,2,3\n0.04,0.1,0.2,0.3,0,0,9.81,1,2,3\n";
  const std::string whole = readStream(text, skip);
  ASSERT_NE(whole.find("bad 1\n7: column 2 (gx)"), std::string::npos) << whole;
  for (const std::size_t chunk : {1u, 7u, 4096u})
    EXPECT_EQ(readChunked(text, chunk, skip), whole) << "chunk " << chunk;

  CsvReadOptions positional;
  positional.no_header = true;
  positional.columns = positionalColumnMap(true);
  const std::string rows = "\n# no header\n0;1;2;3;4;5;9.8\n0.01;1;2;3;4;5;9.8\n";
  const std::string headerless = readStream(rows, positional);
  ASSERT_EQ(headerless.substr(0, 4), "3 0 ") << headerless;
  ASSERT_NE(headerless.find("\n4 0.01 "), std::string::npos) << headerless;
  for (const std::size_t chunk : {1u, 7u, 4096u}) EXPECT_EQ(readChunked(rows, chunk, positional), headerless);
}

}  // namespace
}  // namespace orient
