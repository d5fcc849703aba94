#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "gaitlab/codec.h"

using namespace gaitlab;

namespace {

struct Frames {
  std::vector<std::string> messages;
  std::vector<Framer::Event> errors;
};

Frames frame(const std::string& bytes) {
  Framer framer;
  Frames out;
  for (char c : bytes) {
    Framer::Event e = framer.push(static_cast<uint8_t>(c));
    if (e == Framer::kMessage) out.messages.emplace_back(framer.raw(), framer.size());
    if (e == Framer::kTooLong || e == Framer::kMalformed) out.errors.push_back(e);
  }
  return out;
}

struct StringSink : Sink {
  std::string out;
  void write(const char* d, size_t n) override { out.append(d, n); }
};

}  // namespace

TEST(Framer, SplitsAtUnescapedSemicolons) {
  Frames f = frame("1;3,2,90;0,a/;b;");
  ASSERT_EQ(f.messages.size(), 3u);
  EXPECT_EQ(f.messages[1], "3,2,90");
  EXPECT_EQ(f.messages[2], "0,a/;b");
}

TEST(Framer, SkipsLineEndsBetweenMessages) {
  Frames f = frame("1;\r\n\r\n 2;");
  ASSERT_EQ(f.messages.size(), 2u);
  EXPECT_EQ(f.messages[1], "2");
}

TEST(Framer, AcceptsExactlyTheMaximumLength) {
  Frames f = frame(std::string(kMaxMessage, '7') + ";");
  ASSERT_EQ(f.messages.size(), 1u);
  EXPECT_EQ(f.messages[0].size(), kMaxMessage);
}

TEST(Framer, OverLongMessageIsReportedNotTruncated) {
  // A fixed buffer would hand over the first bytes and then run the tail as a new command.
  Frames f = frame(std::string(kMaxMessage, '1') + "3,0,90;1;");
  ASSERT_EQ(f.errors.size(), 1u);
  EXPECT_EQ(f.errors[0], Framer::kTooLong);
  ASSERT_EQ(f.messages.size(), 1u);
  EXPECT_EQ(f.messages[0], "1");
}

TEST(Framer, EscapedSeparatorInOverLongTailDoesNotEndIt) {
  Frames f = frame(std::string(kMaxMessage + 5, 'x') + "/;3,0,90;");
  ASSERT_EQ(f.errors.size(), 1u);
  EXPECT_TRUE(f.messages.empty());
}

TEST(Framer, NonPrintableBytesMakeTheMessageMalformed) {
  Frames f = frame(std::string("3,0,\x00" "90;1;", 10));
  ASSERT_EQ(f.errors.size(), 1u);
  EXPECT_EQ(f.errors[0], Framer::kMalformed);
  ASSERT_EQ(f.messages.size(), 1u);
}

TEST(Fields, UnescapesAndSplits) {
  Fields fields;
  std::string raw = "0,a/,b,//,";
  ASSERT_TRUE(fields.split(raw.data(), raw.size()));
  ASSERT_EQ(fields.count(), 4u);
  EXPECT_STREQ(fields[1], "a,b");
  EXPECT_STREQ(fields[2], "/");
  EXPECT_STREQ(fields[3], "");
}

TEST(Fields, RejectsDanglingEscapeAndTooManyFields) {
  Fields fields;
  std::string dangling = "1,2/";
  EXPECT_FALSE(fields.split(dangling.data(), dangling.size()));
  std::string many(kMaxFields * 2, ',');
  EXPECT_FALSE(fields.split(many.data(), many.size()));
}

TEST(ParseInt, IsStrict) {
  int32_t v = 0;
  EXPECT_TRUE(parse_int("-2147483648", &v));
  EXPECT_EQ(v, INT32_MIN);
  EXPECT_TRUE(parse_int("2147483647", &v));
  EXPECT_FALSE(parse_int("2147483648", &v));
  EXPECT_FALSE(parse_int("", &v));
  EXPECT_FALSE(parse_int("-", &v));
  EXPECT_FALSE(parse_int(" 1", &v));
  EXPECT_FALSE(parse_int("1.5", &v));
  EXPECT_FALSE(parse_int("0x10", &v));
}

TEST(Crc16, MatchesCcittFalseCheckValue) {
  const uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc16(0xFFFF, check, sizeof check), 0x29B1);
}

TEST(Writer, EscapesTextAndEndsWithSemicolonCrLf) {
  StringSink sink;
  Writer(sink).begin(0).arg(-7).arg("a,b;c/d").end();
  EXPECT_EQ(sink.out, "0,-7,a/,b/;c//d;\r\n");
}

TEST(CommandTable, IdsMatchTheirIndex) {
  for (int32_t i = 0; i < kCommandCount; ++i) EXPECT_EQ(kCommands[i].id, i);
  EXPECT_EQ(command_by_name("set_servo"), cmd_set_servo);
  EXPECT_EQ(command_by_name("nope"), -1);
}
