// What keeps a real robot safe: the clock across micros()'s wrap, the loop watchdog, the
// error codes the host acts on, the per-board pairing PIN and the confirmation of a pairing.
#include <gtest/gtest.h>

#include <string.h>

#include <string>
#include <vector>

#include "gaitlab/pairing.h"
#include "test_support.h"

using namespace gaitlab;
using gaitlab::testing::Bench;
using gaitlab::testing::lines;

namespace {


std::vector<long long> ints(const std::string& message) {
  std::vector<long long> values;
  size_t start = 0;
  for (size_t end; start <= message.size(); start = end + 1) {
    end = message.find(',', start);
    if (end == std::string::npos) end = message.size();
    values.push_back(std::stoll(message.substr(start, end - start)));
  }
  return values;
}

// One servo (0), `steps` rows swinging 60 <-> 120.
std::string upload(int steps) {
  std::string up = "14," + std::to_string(steps) + ",0;";
  std::vector<uint8_t> cells;
  for (int s = 0; s < steps; ++s) cells.push_back(s % 2 ? 120 : 60);
  for (int s = 0; s < steps; s += 50) {
    up += "15," + std::to_string(s);
    for (int k = s; k < s + 50 && k < steps; ++k) up += "," + std::to_string(cells[k]);
    up += ";";
  }
  return up + "16," + std::to_string(crc16(0xFFFF, cells.data(), cells.size())) + ";";
}

// Run the board's loop every `step_us` from its clock's current reading for `span_us`,
// pinging now and then; the clock is 32 bits and wraps as micros() does.
void run_for(Bench& b, uint32_t start, uint64_t span_us, uint32_t step_us) {
  for (uint64_t t = 0; t <= span_us; t += step_us) {
    b.hw.advance_to(static_cast<uint32_t>(start + t));
    if ((t / step_us) % 8 == 0) b.link.input += "27;";
    b.fw.poll();
  }
}

}  // namespace

TEST(ClockWrap, APlayAcrossMicrosWrapKeepsItsScheduleAndPositiveTimes) {
  const uint32_t start = 0xFFFFFFFFu - 30000u;  // micros() wraps 30 ms into the play
  Bench b;
  b.hw.advance_to(start);
  b.fw.begin();  // a board booted 71.6 minutes ago
  std::string acks = b.send(upload(4) + "17,1,25000,1;");  // ends with step 0's sample
  ASSERT_NE(acks.find("13,17,4;"), std::string::npos);
  run_for(b, start, 200000, 100);
  std::vector<std::string> out = lines(acks + b.link.take());
  std::vector<std::vector<long long>> samples;
  for (const auto& l : out) {
    if (l.rfind("18,", 0) == 0) samples.push_back(ints(l));
  }
  ASSERT_EQ(samples.size(), 4u);
  for (size_t k = 0; k < samples.size(); ++k) {
    EXPECT_EQ(samples[k][2], static_cast<long long>(k));  // every step, none skipped
    EXPECT_GE(samples[k][1], static_cast<long long>(k) * 25000);
    EXPECT_LT(samples[k][1], static_cast<long long>(k) * 25000 + 200);
  }
  ASSERT_EQ(out.back().rfind("19,", 0), 0u);
  EXPECT_EQ(ints(out.back())[1], 100000);  // play_done at 100 ms, not 2^32 us later
}

TEST(ClockWrap, APlayLongerThanTheWrapRunsToItsEndWithTimesPast35Minutes) {
  // 500 steps of 10 s: 83 minutes, past micros()'s wrap (71.6 min) and int32 us (35.8 min).
  Bench b;
  std::string acks = b.send("26,60000;" + upload(500) + "17,1,10000000,50;");
  ASSERT_NE(acks.find("13,17,500;"), std::string::npos);
  run_for(b, 0, 5000000000ull + 1000000ull, 1000000);
  std::vector<std::string> out = lines(acks + b.link.take());
  std::vector<long long> times;
  for (const auto& l : out) {
    if (l.rfind("18,", 0) == 0) times.push_back(ints(l)[1]);
  }
  ASSERT_EQ(times.size(), 10u);  // steps 0, 50, ... 450
  for (size_t k = 0; k < times.size(); ++k) EXPECT_EQ(times[k], static_cast<long long>(k) * 500000000ll);
  std::vector<long long> done = ints(out.back());
  ASSERT_EQ(done[0], 19);
  EXPECT_EQ(done[1], 5000000000ll);
  EXPECT_EQ(done[2], 500);  // every step played
  EXPECT_EQ(done[6], 0);    // none skipped
  EXPECT_FALSE(b.fw.playing());
}

TEST(ClockWrap, TheHostSilenceWatchdogFiresAcrossTheWrap) {
  const uint32_t start = 0xFFFFFFFFu - 50000u;
  Bench b;
  b.hw.advance_to(start);
  b.fw.begin();
  b.send("26,200;3,0,60;");
  b.run_until(start + 150000u);  // wrapped: 100 ms after 0
  EXPECT_EQ(b.hw.command(0), 60);
  for (uint32_t t = 100000; t <= 400000; t += 100) {
    b.hw.advance_to(t);
    b.fw.poll();
  }
  EXPECT_EQ(b.hw.command(0), 90);
  std::vector<std::string> out = lines(b.link.take());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].substr(0, 3), "28,");
}

TEST(LoopWatchdog, ArmedAtBootFedEveryLoopPassAndExpiresWhenTheLoopHangs) {
  Bench b;
  EXPECT_EQ(b.hw.loop_watchdog_timeout_ms(), Firmware::kLoopWatchdogMs);
  b.send(upload(4) + "17,100,25000,1;");
  for (uint32_t t = 0; t < 5000000; t += 1000) {  // a busy play, a ping every 8 ms: always fed
    b.hw.advance_to(t);
    if (t % 8000 == 0) b.link.input += "27;";
    b.fw.poll();
    ASSERT_FALSE(b.hw.loop_watchdog_expired()) << t;
  }
  b.hw.advance_to(5000000 + Firmware::kLoopWatchdogMs * 1000 + 1000);  // the loop hung
  EXPECT_TRUE(b.hw.loop_watchdog_expired());
}

TEST(LoopWatchdog, AFloodDoesNotStarveIt) {
  Bench b;
  b.link.input = std::string(200000, 'x');  // bytes faster than the loop can read them
  for (uint32_t t = 0; t < 2 * Firmware::kLoopWatchdogMs * 1000; t += 5000) {
    b.hw.advance_to(t);
    b.fw.poll();  // each pass reads a bounded number of bytes, then feeds and ticks
    ASSERT_FALSE(b.hw.loop_watchdog_expired()) << t;
  }
}

TEST(LoopWatchdog, TheBoardItRestartsBootsIntoTheRestPose) {
  Bench b;
  b.send(upload(4) + "17,100,25000,1;");
  b.run_until(60000);
  EXPECT_NE(b.hw.command(0), 90);  // mid-gait
  b.hw.advance_to(60000 + Firmware::kLoopWatchdogMs * 1000 + 1000);
  ASSERT_TRUE(b.hw.loop_watchdog_expired());
  Firmware rebooted(b.hw, default_board_config());  // what the restart runs: setup() again
  rebooted.begin();
  BoardConfig config = default_board_config();
  for (int id = 0; id < kServoCount; ++id) EXPECT_EQ(b.hw.command(id), config.rest_pose[id]) << id;
  EXPECT_FALSE(rebooted.playing());
  EXPECT_FALSE(rebooted.watchdog_armed());
  EXPECT_FALSE(b.hw.loop_watchdog_expired());  // armed afresh
}

TEST(Errors, EveryRefusalCarriesItsCodeAndEveryCodeHasAMessage) {
  Bench b;
  EXPECT_EQ(b.send("3,0,10;"), "0,3,10,angle outside the servo's limits;\r\n");
  EXPECT_EQ(b.send("nonsense;"), "0,-1,4,unknown command;\r\n");
  EXPECT_STREQ(error_message(err_busy), "busy playing: send stop first");
  EXPECT_STREQ(error_message(kOk), "");
  for (int code = 1; code <= 33; ++code) EXPECT_GT(strlen(error_message(static_cast<Error>(code))), 0u) << code;
}

TEST(Limits, GetLimitsReportsTheEnforcedAndTheCompiledRange) {
  Bench b;
  EXPECT_EQ(b.send("30,1;"), "13,30,1,59,180,59,180;\r\n");
  EXPECT_EQ(b.send("29,1,100,170;30,1;"), "13,29,1;\r\n13,30,1,100,170,59,180;\r\n");
  EXPECT_EQ(b.send("30,-1;"), "0,30,9,servo id must be 0-9;\r\n");
}

TEST(DefaultLimits, KeepTheRestPoseAndAreNarrowerThanTheServosRange) {
  BoardConfig c = default_board_config();
  for (int id = 0; id < kServoCount; ++id) {
    EXPECT_LE(c.servo_min[id], c.rest_pose[id]) << id;
    EXPECT_GE(c.servo_max[id], c.rest_pose[id]) << id;
    EXPECT_EQ(c.pulse_min_us[id], 700) << id;
    EXPECT_EQ(c.pulse_max_us[id], 2300) << id;
  }
  for (int id = 0; id < 3; ++id) {  // the right leg is the left one mirrored
    EXPECT_GT(c.servo_min[id], 0) << id;
    EXPECT_EQ(c.servo_max[id + 3], 180 - c.servo_min[id]) << id;
  }
}

TEST(Pairing, ThePinIsTheFlashedOneElseTheKeptOneElseANewDraw) {
  char pin[kPinDigits + 1];
  EXPECT_FALSE(choose_pin("482913", "111111", 7, pin));
  EXPECT_STREQ(pin, "482913");
  EXPECT_FALSE(choose_pin("", "111111", 7, pin));
  EXPECT_STREQ(pin, "111111");
  EXPECT_TRUE(choose_pin("12345", "", 4000123456u, pin));  // a flashed PIN of 5 digits is not used
  EXPECT_STREQ(pin, "123456");
  EXPECT_TRUE(choose_pin("", "", 7, pin));
  EXPECT_STREQ(pin, "000007");
  EXPECT_FALSE(valid_pin("12a456"));
  EXPECT_FALSE(valid_pin("1234567"));
  EXPECT_FALSE(valid_pin(nullptr));
}

TEST(Pairing, TheBootBannerIsOneLineTheHostIgnores) {
  char line[160];
  size_t n = boot_banner(line, sizeof line, "246f28a1b2c4", "gaitlab-robot", "482913", true);
  EXPECT_EQ(std::string(line, n),
            "# gaitlab-fw board 246f28a1b2c4 bluetooth gaitlab-robot pin 482913 (restarted by the loop watchdog);\r\n");
  Framer framer;
  Framer::Event last = Framer::kNone;
  for (size_t i = 0; i < n; ++i) {
    Framer::Event e = framer.push(static_cast<uint8_t>(line[i]));
    if (e != Framer::kNone) last = e;
  }
  EXPECT_EQ(last, Framer::kMessage);  // one message, whose first field is no command id
  int32_t id = 0;
  Fields fields;
  ASSERT_TRUE(fields.split(framer.raw(), framer.size()));
  EXPECT_FALSE(parse_int(fields[0], &id));
}

TEST(Pairing, ARequestIsAcceptedOnlyByAPressThatStartsInsideTheWindow) {
  PairingConfirm p;
  EXPECT_EQ(p.poll(true, 0), PairingConfirm::kIdle);
  p.request(123456, 1000);
  EXPECT_EQ(p.poll(true, 2000), PairingConfirm::kWaiting);  // held since before: not a press
  EXPECT_EQ(p.poll(false, 3000), PairingConfirm::kWaiting);
  EXPECT_EQ(p.poll(true, 4000), PairingConfirm::kAccept);
  EXPECT_FALSE(p.pending());
  p.request(654321, 0);
  EXPECT_EQ(p.poll(false, 29000000), PairingConfirm::kWaiting);
  EXPECT_EQ(p.poll(false, 30000001), PairingConfirm::kReject);
  EXPECT_EQ(p.poll(true, 30000002), PairingConfirm::kIdle);  // answered once
}
