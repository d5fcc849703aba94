#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "test_support.h"

using namespace gaitlab;
using gaitlab::testing::Bench;
using gaitlab::testing::lines;

namespace {


size_t count_prefix(const std::vector<std::string>& ls, const std::string& prefix) {
  size_t n = 0;
  for (const auto& l : ls) n += l.compare(0, prefix.size(), prefix) == 0;
  return n;
}

// A 4-step, 2-servo table on servos 0 and 1: hip swings 60..120 while the knee is down.
std::string upload_small_table() {
  return "14,4,0,1;15,0,60,60,120,60;15,2,120,120,60,120;16,";
}

uint16_t small_table_crc() {
  const uint8_t cells[] = {60, 60, 120, 60, 120, 120, 60, 120};
  return crc16(0xFFFF, cells, sizeof cells);
}

}  // namespace

TEST(Encoders, FullQuadratureEdgesAreReportedAsPulses) {
  EXPECT_EQ(gaitlab::pulses_of_edges(0), 0);
  EXPECT_EQ(gaitlab::pulses_of_edges(3), 0);
  EXPECT_EQ(gaitlab::pulses_of_edges(4), 1);
  EXPECT_EQ(gaitlab::pulses_of_edges(1600), 400);     // one turn of the 400 P/R wheel encoder
  EXPECT_EQ(gaitlab::pulses_of_edges(-1), -1);        // floor: back past zero is a pulse back
  EXPECT_EQ(gaitlab::pulses_of_edges(-4), -1);
  EXPECT_EQ(gaitlab::pulses_of_edges(-5), -2);
  EXPECT_EQ(gaitlab::pulses_of_edges(-1600), -400);
  for (int64_t e = -40; e < 40; ++e)                   // each pulse is 4 edges wide, none lost at zero
    EXPECT_EQ(gaitlab::pulses_of_edges(e + 4), gaitlab::pulses_of_edges(e) + 1) << e;
}

TEST(Firmware, BootsIntoTheRestPoseWithTheWatchdogDisarmed) {
  Bench b;
  BoardConfig cfg = default_board_config();
  for (int id = 0; id < kServoCount; ++id) EXPECT_EQ(b.hw.command(id), cfg.rest_pose[id]);
  EXPECT_FALSE(b.fw.watchdog_armed());
}

TEST(Firmware, SetServoDrivesTheServoAndArmsTheWatchdog) {
  Bench b;
  EXPECT_EQ(b.send("3,2,50;"), "");
  EXPECT_EQ(b.hw.command(2), 50);
  EXPECT_TRUE(b.fw.watchdog_armed());
}

TEST(Firmware, RefusedCommandsAreNotExecuted) {
  Bench b;
  b.send("3,2,181;");
  b.send(std::string(300, '9') + "3,2,10;");  // an over-long message whose tail is a valid command
  EXPECT_EQ(b.hw.command(2), 90);
  EXPECT_FALSE(b.fw.watchdog_armed());
}

TEST(Watchdog, FiresAfterHostSilenceAndGoesToRest) {
  Bench b;
  b.send("26,200;3,0,60;");
  b.run_until(150000);
  EXPECT_EQ(b.hw.command(0), 60);
  b.send("27;");  // a ping feeds it
  b.run_until(300000);
  EXPECT_EQ(b.hw.command(0), 60);
  b.run_until(600000);
  EXPECT_EQ(b.hw.command(0), 90);
  std::vector<std::string> out = lines(b.link.take());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].substr(0, 3), "28,");
  EXPECT_FALSE(b.fw.watchdog_armed());
}

TEST(Watchdog, StaysQuietAtRest) {
  Bench b;
  EXPECT_EQ(b.send("26,100;3,0,60;21;"), "13,26,100;\r\n13,21;\r\n");
  b.link.take();
  b.run_until(2000000);
  EXPECT_EQ(b.link.take(), "");
}

TEST(Player, PlaysOnTheBoardClockAndReportsFinalCounts) {
  Bench b;
  std::string crc = std::to_string(small_table_crc());
  ASSERT_EQ(b.send(upload_small_table() + crc + ";"), "13,14,4;\r\n13,15,2;\r\n13,15,4;\r\n13,16,4;\r\n");
  EXPECT_EQ(b.send("17,2,25000,1;"), "13,17,8;\r\n18,0,0,0,0,0;\r\n");
  EXPECT_TRUE(b.fw.playing());
  for (uint32_t t = 0; t <= 200000; t += 100) {
    b.hw.advance_to(t);
    b.fw.poll();
    if (t % 100000 == 0) b.link.input += "27;";
  }
  std::vector<std::string> out = lines(b.link.take());
  EXPECT_EQ(count_prefix(out, "18,"), 7u);  // steps 1-7
  EXPECT_EQ(out[0], "18,25000,1,0,0,0");
  ASSERT_EQ(count_prefix(out, "19,"), 1u);
  EXPECT_EQ(out.back().substr(0, 12), "19,200000,8,");
  EXPECT_FALSE(b.fw.playing());
  EXPECT_EQ(b.hw.command(1), 160);  // back at rest, legs lifted
}

TEST(Player, RefusesInterferenceWhilePlayingButStopWorks) {
  Bench b;
  b.send(upload_small_table() + std::to_string(small_table_crc()) + ";");
  b.send("17,10,25000,4;");
  EXPECT_EQ(b.send("3,0,90;"), "0,3,7,busy playing: send stop first;\r\n");
  EXPECT_EQ(b.send("14,4,0;"), "0,14,7,busy playing: send stop first;\r\n");
  EXPECT_EQ(b.send("20;"), "13,20;\r\n");
  EXPECT_FALSE(b.fw.playing());
  EXPECT_EQ(b.hw.command(0), 90);
}

TEST(Player, WatchdogStopsAPlayWhoseHostWentSilent) {
  Bench b;
  b.send("26,100;" + upload_small_table() + std::to_string(small_table_crc()) + ";17,100,25000,100;");
  b.link.take();
  b.run_until(300000);
  EXPECT_FALSE(b.fw.playing());
  std::vector<std::string> out = lines(b.link.take());
  EXPECT_EQ(count_prefix(out, "28,"), 1u);
  EXPECT_EQ(count_prefix(out, "19,"), 0u);
}

TEST(Player, AfterAStallSkipsToTheStepTheClockSaysAndCountsTheSkippedOnes) {
  Bench b;
  b.send(upload_small_table() + std::to_string(small_table_crc()) + ";17,2,25000,1;");
  b.link.take();
  b.hw.advance_to(80000);  // the loop stalled for three periods: steps 1 and 2 are past
  b.fw.poll();
  b.fw.poll();  // nothing more is due at the same time: no burst of missed steps
  b.hw.advance_to(100000);
  b.fw.poll();
  std::vector<std::string> out = lines(b.link.take());
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0], "18,80000,3,0,0,2");   // step 3 at once, phase kept; 2 skipped so far
  EXPECT_EQ(out[1], "18,100000,4,0,0,2");  // step 4 on time
  EXPECT_EQ(b.hw.command(0), 60);          // row 0 of the second cycle (step 4)
  b.run_until(400000);
  std::vector<std::string> rest = lines(b.link.take());
  ASSERT_FALSE(rest.empty());
  EXPECT_EQ(rest.back().substr(0, 12), "19,200000,6,");  // 8 steps due, 6 played
  EXPECT_EQ(rest.back().substr(rest.back().size() - 4), ",0,2");  // none played late, 2 skipped
}

TEST(Player, AStallPastTheEndSkipsTheRestAndEndsThePlay) {
  Bench b;
  b.send(upload_small_table() + std::to_string(small_table_crc()) + ";17,1,25000,1;");
  b.link.take();
  b.hw.advance_to(500000);  // stalled past the whole 100 ms play
  b.fw.poll();
  std::vector<std::string> out = lines(b.link.take());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].substr(0, 12), "19,500000,1,");  // only step 0 ran
  EXPECT_EQ(out[0].substr(out[0].size() - 4), ",0,3");
  EXPECT_FALSE(b.fw.playing());
  EXPECT_EQ(b.hw.command(1), 160);  // at rest
}

TEST(Player, AStepPlayedLateInItsPeriodIsCountedLate) {
  Bench b;
  b.send(upload_small_table() + std::to_string(small_table_crc()) + ";17,1,25000,1;");
  b.link.take();
  b.hw.advance_to(40000);  // step 1 (due at 25 ms) runs 15 ms late: past half its period
  b.fw.poll();
  b.run_until(200000);
  std::vector<std::string> out = lines(b.link.take());
  EXPECT_EQ(out[0], "18,40000,1,0,0,0");
  EXPECT_EQ(out.back().substr(out.back().size() - 4), ",1,0");
}

TEST(Player, AFullSizeTableFitsAndTheLegsMoveTheWheels) {
  Bench b;
  std::string up = "14,200,0,1,2,3,4,5;";
  std::vector<uint8_t> cells;
  for (int s = 0; s < 200; ++s) {
    int hip = s < 100 ? 60 + s * 60 / 100 : 120 - (s - 100) * 60 / 100;
    int knee = s < 100 ? 160 : 60;  // lifted on the way forward, down on the way back
    uint8_t row[6] = {static_cast<uint8_t>(hip), static_cast<uint8_t>(knee), 90,
                      static_cast<uint8_t>(180 - hip), static_cast<uint8_t>(180 - knee), 90};
    cells.insert(cells.end(), row, row + 6);
  }
  for (int s = 0; s < 200; s += 8) {
    up += "15," + std::to_string(s);
    for (int i = s * 6; i < (s + 8) * 6; ++i) up += "," + std::to_string(cells[i]);
    up += ";";
  }
  up += "16," + std::to_string(crc16(0xFFFF, cells.data(), cells.size())) + ";";
  std::string acks = b.send(up);
  EXPECT_NE(acks.find("13,16,200;"), std::string::npos) << acks;
  b.send("17,1,25000,50;");
  for (uint32_t t = 0; t <= 5000000; t += 100000) {
    b.run_until(t);
    b.link.input += "27;";
  }
  std::vector<std::string> out = lines(b.link.take());
  ASSERT_EQ(count_prefix(out, "19,"), 1u);
  int left = 0, right = 0, late = -1, skipped = -1;
  sscanf(out.back().c_str(), "19,%*d,%*d,%d,%d,%d,%d", &left, &right, &late, &skipped);
  EXPECT_GT(left, 50);
  EXPECT_GT(right, 50);
  EXPECT_EQ(late, 0);
  EXPECT_EQ(skipped, 0);
}

TEST(Encoders, ResetZeroesTheCounts) {
  Bench b;
  b.send("3,1,60;3,0,60;");
  b.run_until(200000);
  b.send("3,0,120;");
  b.run_until(400000);
  b.send("27;3,0,60;");
  b.run_until(600000);
  std::string before = b.send("9,0;");
  EXPECT_NE(before, "10,0;\r\n");
  b.send("23;");
  EXPECT_EQ(b.send("9,0;"), "10,0;\r\n");
}

TEST(Limits, SetLimitsNarrowsWhatSetServoTableRowsAndSetRestAccept) {
  Bench b;
  EXPECT_EQ(b.send("29,0,60,120;"), "13,29,0;\r\n");
  EXPECT_EQ(b.fw.servo_min(0), 60);
  EXPECT_EQ(b.fw.servo_max(0), 120);
  EXPECT_EQ(b.send("3,0,50;"), "0,3,10,angle outside the servo's limits;\r\n");
  EXPECT_EQ(b.send("3,0,121;"), "0,3,10,angle outside the servo's limits;\r\n");
  EXPECT_EQ(b.hw.command(0), 90);
  EXPECT_FALSE(b.fw.watchdog_armed());  // a refused set_servo drives nothing
  EXPECT_EQ(b.send("3,0,60;3,0,120;"), "");
  EXPECT_EQ(b.hw.command(0), 120);
  EXPECT_EQ(b.send("3,1,170;"), "");  // the other servos keep theirs
  EXPECT_EQ(b.hw.command(1), 170);
  EXPECT_EQ(b.send("14,2,0,1;15,0,90,90,130,90;"), "13,14,2;\r\n0,15,10,angle outside the servo's limits;\r\n");
  EXPECT_EQ(b.send("15,0,90,90,120,170;"), "13,15,2;\r\n");
  EXPECT_EQ(b.send("22,0,130;"), "0,22,10,angle outside the servo's limits;\r\n");
  EXPECT_EQ(b.send("22,0,100;21;"), "13,22,0;\r\n13,21;\r\n");
  EXPECT_EQ(b.hw.command(0), 100);
}

TEST(Limits, RefusalsNameTheReasonAndChangeNothing) {
  Bench b;
  EXPECT_EQ(b.send("29,10,0,180;"), "0,29,9,servo id must be 0-9;\r\n");
  EXPECT_EQ(b.send("29,-1,0,180;"), "0,29,9,servo id must be 0-9;\r\n");
  EXPECT_EQ(b.send("29,0,120,60;"), "0,29,17,min angle above max angle;\r\n");
  EXPECT_EQ(b.send("29,0,0,181;"), "0,29,18,limits outside the board's compiled limits;\r\n");
  EXPECT_EQ(b.send("29,0,-1,90;"), "0,29,18,limits outside the board's compiled limits;\r\n");
  EXPECT_EQ(b.send("29,0,60;"), "0,29,5,wrong number of arguments;\r\n");
  // Servo 1 rests at 160 (leg lifted): limits that exclude it need the rest moved first.
  EXPECT_EQ(b.send("29,1,60,150;"), "0,29,19,rest angle outside the new limits: set_rest inside them first;\r\n");
  BoardConfig compiled = default_board_config();
  for (int id = 0; id < kServoCount; ++id) {
    EXPECT_EQ(b.fw.servo_min(id), compiled.servo_min[id]);
    EXPECT_EQ(b.fw.servo_max(id), compiled.servo_max[id]);
  }
  EXPECT_EQ(b.send("22,1,140;29,1,60,150;"), "13,22,1;\r\n13,29,1;\r\n");
  EXPECT_EQ(b.send("set_limits,2,50,135;"), "13,29,2;\r\n");  // by name, as typed in a monitor
}

TEST(Limits, NeverPastTheCompiledLimitsButWidenBackUpToThem) {
  BoardConfig narrow = default_board_config();
  for (int id = 0; id < kServoCount; ++id) {
    narrow.servo_min[id] = 20;
    narrow.servo_max[id] = 160;
  }
  Bench b(narrow);
  EXPECT_EQ(b.send("29,0,10,150;"), "0,29,18,limits outside the board's compiled limits;\r\n");
  EXPECT_EQ(b.send("29,0,30,170;"), "0,29,18,limits outside the board's compiled limits;\r\n");
  EXPECT_EQ(b.send("29,0,60,120;29,0,20,160;"), "13,29,0;\r\n13,29,0;\r\n");
  EXPECT_EQ(b.send("3,0,20;"), "");
  EXPECT_EQ(b.hw.command(0), 20);
  EXPECT_EQ(b.send("3,0,19;"), "0,3,10,angle outside the servo's limits;\r\n");
}

TEST(Limits, RefusedWhilePlayingAndTheTableIsUploadedAgainAfter) {
  Bench b;
  b.send(upload_small_table() + std::to_string(small_table_crc()) + ";");
  b.send("17,10,25000,4;");
  EXPECT_EQ(b.send("29,0,70,110;"), "0,29,7,busy playing: send stop first;\r\n");
  EXPECT_EQ(b.fw.servo_min(0), default_board_config().servo_min[0]);
  EXPECT_EQ(b.send("20;29,0,70,110;"), "13,20;\r\n13,29,0;\r\n");
  // The loaded table swings servo 0 to 60 and 120: checked against the old limits, so gone.
  EXPECT_EQ(b.send("17,1,25000,1;"),
            "0,17,20,no table loaded: send table_begin/, table_rows and table_end;\r\n");
  EXPECT_FALSE(b.fw.playing());
  // A half-uploaded one too: its next rows have no table to go into.
  EXPECT_EQ(b.send("14,2,0,1;15,0,90,90;29,1,60,170;15,1,90,90;"),
            "13,14,2;\r\n13,15,1;\r\n13,29,1;\r\n0,15,28,no table started: send table_begin first;\r\n");
}

TEST(Limits, StopAndTheWatchdogRestInsideTheNewLimits) {
  Bench b;
  EXPECT_EQ(b.send("22,1,150;29,1,100,150;26,100;3,1,120;"), "13,22,1;\r\n13,29,1;\r\n13,26,100;\r\n");
  EXPECT_EQ(b.hw.command(1), 120);
  b.run_until(300000);
  EXPECT_EQ(b.hw.command(1), 150);
  EXPECT_EQ(lines(b.link.take()).size(), 1u);  // watchdog_fired
}
