// The ESP32 entry file runs its setup() and loop() against the host stand-ins.
#include <gtest/gtest.h>

#include <Arduino.h>

void setup();
void loop();

TEST(Esp32Entry, SetupOpensUsbSerialAndLoopAnswersIdentify) {
  setup();
  EXPECT_EQ(Serial.baud(), 115200ul);
  EXPECT_EQ(host::pin_mode(2), OUTPUT);
  Serial.input += "11;4,0,1;";
  loop();
  EXPECT_EQ(Serial.output, "12,gaitlab-fw,2,10,6000,0;\r\n");  // no IMU answers on the stand-in bus
  EXPECT_EQ(host::pin_level(2), HIGH);
}
