// The ESP32 entry file runs its setup() and loop() against the host stand-ins.
#include <gtest/gtest.h>

#include <Arduino.h>
#include <BluetoothSerial.h>
#include <ESP32Encoder.h>
#include <ESP32Servo.h>
#include <Preferences.h>
#include <esp_task_wdt.h>

#include <string>

void setup();
void loop();

namespace {

// setup() runs once per test binary: every check of the booted board is in this one test.
class Esp32Board : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    host::set_micros(1000);
    setup();
  }
};

}  // namespace

TEST_F(Esp32Board, BootsPrintsItsBannerAndAnswersIdentifyOverUsb) {
  EXPECT_EQ(Serial.baud(), 115200ul);
  EXPECT_EQ(host::pin_mode(2), OUTPUT);
  // One line at boot: board id (eFuse MAC), Bluetooth name and the PIN drawn at first boot.
  EXPECT_EQ(Serial.output, "# gaitlab-fw board 246f28a1b2c4 bluetooth gaitlab-robot pin 824913;\r\n");
  Serial.output.clear();
  Serial.input += "11;4,0,1;";
  loop();
  EXPECT_EQ(Serial.output, "12,gaitlab-fw,3,10,6000,0,246f28a1b2c4;\r\n");  // no IMU answers on the stand-in bus
  EXPECT_EQ(host::pin_level(2), HIGH);
  Serial.output.clear();
}

TEST_F(Esp32Board, ReportsEncoderPulsesNotTheFullQuadratureEdgesItCounts) {
  ASSERT_EQ(ESP32Encoder::attached().size(), 2u);
  ESP32Encoder::attached()[0]->setCount(1600);   // one turn of the 400 P/R left wheel: 1600 edges
  ESP32Encoder::attached()[1]->setCount(-6);     // the right wheel a pulse and a half back
  Serial.output.clear();
  Serial.input += "9,0;9,1;";
  loop();
  EXPECT_EQ(Serial.output, "10,400;\r\n10,-2;\r\n");
  ESP32Encoder::attached()[0]->setCount(0);
  ESP32Encoder::attached()[1]->setCount(0);
  Serial.output.clear();
}

TEST_F(Esp32Board, KeepsThePinItDrewAtFirstBootInFlash) {
  char kept[8] = {};
  Preferences store;
  store.begin("gaitlab", true);
  store.getString("bt_pin", kept, sizeof kept);
  EXPECT_STREQ(kept, "824913");
}

TEST_F(Esp32Board, WatchesTheLoopWithTheTaskWatchdogAndFeedsItEveryPass) {
  EXPECT_TRUE(host::task_watchdog.subscribed);
  EXPECT_TRUE(host::task_watchdog.panic);  // a hung loop restarts the board, which boots at rest
  EXPECT_EQ(host::task_watchdog.timeout_s, 3u);
  unsigned long before = host::task_watchdog.feeds;
  loop();
  loop();
  EXPECT_EQ(host::task_watchdog.feeds, before + 2);
}

TEST_F(Esp32Board, DrivesTheServosWithTheHitecPulseWidths) {
  ASSERT_EQ(Servo::attached().count(13), 1u);  // servo 0 (left.1)
  EXPECT_EQ(Servo::attached()[13], std::make_pair(700, 2300));
  EXPECT_EQ(Servo::attached()[17], std::make_pair(700, 2300));  // servo 2: HS-645MG, same figures
}

// GPIO 0, 2, 5, 12 and 15 set the boot mode and flash voltage at reset: an input that something
// drives (an encoder stopped on a high line) may keep the board from booting.
TEST_F(Esp32Board, NoDrivenInputSitsOnAStrappingPin) {
  ASSERT_EQ(ESP32Encoder::pins().size(), 4u);
  for (int pin : ESP32Encoder::pins()) {
    for (int strapping : {0, 2, 5, 12, 15}) EXPECT_NE(pin, strapping) << "an encoder line on GPIO" << pin;
  }
  for (int strapping : {0, 2, 5, 12, 15}) EXPECT_NE(host::pin_mode(strapping), INPUT) << "GPIO" << strapping;
}

TEST_F(Esp32Board, SecureSimplePairingWaitsForAPressOfButtonZero) {
  BluetoothSerial* bt = BluetoothSerial::started();
  ASSERT_NE(bt, nullptr);
  EXPECT_TRUE(bt->ssp_);
  EXPECT_EQ(bt->pin_, "824913");  // for legacy-pairing hosts
  digitalWrite(34, HIGH);         // button 0 up (active low)
  Serial.output.clear();
  bt->confirm_request_(314159);   // the Bluetooth stack: a host asks to pair
  loop();
  EXPECT_EQ(Serial.output,
            "# pair request: passkey 314159 - press button 0 within 30 s if the computer shows the same;\r\n");
  EXPECT_EQ(host::pin_level(2), HIGH);  // LED 0 lit while it waits
  loop();
  EXPECT_EQ(bt->replies, "");  // nobody pressed: no answer yet
  digitalWrite(34, LOW);       // pressed
  loop();
  EXPECT_EQ(bt->replies, "1");
  EXPECT_EQ(host::pin_level(2), LOW);
  digitalWrite(34, HIGH);
  bt->confirm_request_(271828);  // another request, nobody at the robot: rejected after 30 s
  loop();
  host::set_micros(1000 + 31000000ul);
  loop();
  EXPECT_EQ(bt->replies, "10");
}
