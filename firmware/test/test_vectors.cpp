// The shared wire vectors (test/vectors.txt), run through the C++ codec and firmware.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "test_support.h"

using namespace gaitlab;

namespace {

std::string unescape(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '\\' || i + 1 == s.size()) {
      out += s[i];
      continue;
    }
    char c = s[++i];
    if (c == 'r') out += '\r';
    else if (c == 'n') out += '\n';
    else if (c == 't') out += '\t';
    else if (c == 'x') {
      out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else out += c;
  }
  return out;
}

std::vector<std::vector<std::string>> load(const std::string& kind) {
  std::ifstream file(GAITLAB_VECTORS);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(file, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cols;
    std::stringstream ss(line);
    std::string col;
    while (std::getline(ss, col, '\t')) cols.push_back(unescape(col));
    if (line.back() == '\t') cols.push_back("");
    if (!cols.empty() && cols[0] == kind) rows.push_back(cols);
  }
  return rows;
}

}  // namespace

TEST(Vectors, FileHasBothKinds) {
  EXPECT_GE(load("codec").size(), 5u);
  EXPECT_GE(load("exchange").size(), 30u);
}

TEST(Vectors, CodecDecodesAndEncodes) {
  for (const auto& row : load("codec")) {
    const std::string& wire = row[1];
    Framer framer;
    Framer::Event last = Framer::kNone;
    for (char c : wire) last = framer.push(static_cast<uint8_t>(c));
    ASSERT_EQ(last, Framer::kMessage) << wire;
    Fields fields;
    ASSERT_TRUE(fields.split(framer.raw(), framer.size())) << wire;
    ASSERT_EQ(fields.count(), row.size() - 2) << wire;
    for (size_t i = 0; i < fields.count(); ++i) EXPECT_EQ(fields[i], row[i + 2]) << wire;
  }
}

TEST(Vectors, FreshBoardAnswersEachExchange) {
  for (const auto& row : load("exchange")) {
    gaitlab::testing::Bench bench;
    EXPECT_EQ(bench.send(row[1]), row[2]) << "request: " << row[1];
  }
}
