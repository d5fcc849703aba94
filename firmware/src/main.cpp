// ESP32 entry: the robot control board's pins and libraries behind gaitlab::Hardware.
//
// Everything the board decides (protocol, gait player, watchdog, limits) lives in the
// portable core (lib/gaitlab_core); this file only maps it onto the ESP32. The host build
// compiles it against stand-ins for the Arduino calls it uses (host/arduino/).
#include <Arduino.h>
#include <BluetoothSerial.h>
#include <ESP32Encoder.h>
#include <ESP32Servo.h>
#include <Wire.h>

#include "gaitlab/firmware.h"

namespace {

// Pin map: see README.md "Pin map" (GPIO12 for encoder 1B is from the seed report).
const int kServoPins[gaitlab::kServoCount] = {13, 16, 17, 18, 19, 23, 25, 32, 33, 15};
const int kLedPins[gaitlab::kLedCount] = {2, 4, 5};
const int kButtonPins[gaitlab::kButtonCount] = {34, 35};  // input-only, external pull-ups
const int kPotPin = 36;                                   // ADC1: ADC2 is unusable with Bluetooth on
const int kEncoderPins[gaitlab::kEncoderCount][2] = {{14, 12}, {26, 27}};
const int kImuSda = 21, kImuScl = 22;
const uint8_t kImuAddress = 0x68;  // MPU-6050
const long kUsbBaud = 115200;
const char kBluetoothName[] = "gaitlab-robot";

// A Stream (USB serial or Bluetooth SPP) as a firmware port.
class StreamLink : public gaitlab::Link {
 public:
  explicit StreamLink(Stream& stream) : stream_(stream) {}
  int read() override { return stream_.available() > 0 ? stream_.read() : -1; }
  void write(const char* data, size_t size) override {
    stream_.write(reinterpret_cast<const uint8_t*>(data), size);
  }

 private:
  Stream& stream_;
};

class BoardHardware : public gaitlab::Hardware {
 public:
  void begin();
  uint32_t micros() override { return static_cast<uint32_t>(::micros()); }
  void write_servo(int id, int degrees) override { servo_[id].write(degrees); }
  void write_led(int id, bool on) override { digitalWrite(kLedPins[id], on ? HIGH : LOW); }
  bool read_button(int id) override { return digitalRead(kButtonPins[id]) == LOW; }  // active low
  int read_pot() override { return analogRead(kPotPin) >> 4; }                    // 12 bits -> 0-255
  int32_t read_encoder(int id) override { return static_cast<int32_t>(encoder_[id].getCount()); }
  bool read_imu(gaitlab::ImuSample* out) override;
  bool imu_fitted() override { return imu_; }

 private:
  bool begin_imu();
  Servo servo_[gaitlab::kServoCount];
  ESP32Encoder encoder_[gaitlab::kEncoderCount];
  bool imu_ = false;
};

void BoardHardware::begin() {
  for (int t = 0; t < 4; ++t) ESP32PWM::allocateTimer(t);
  for (int id = 0; id < gaitlab::kServoCount; ++id) {
    servo_[id].setPeriodHertz(50);
    servo_[id].attach(kServoPins[id], 500, 2400);
  }
  for (int id = 0; id < gaitlab::kLedCount; ++id) pinMode(kLedPins[id], OUTPUT);
  for (int id = 0; id < gaitlab::kButtonCount; ++id) pinMode(kButtonPins[id], INPUT);
  // Board revision 1.1 uses the ESP32's internal pull-ups on the encoder lines.
  ESP32Encoder::useInternalWeakPullResistors = puType::up;
  for (int id = 0; id < gaitlab::kEncoderCount; ++id) {
    encoder_[id].attachFullQuad(kEncoderPins[id][0], kEncoderPins[id][1]);
    encoder_[id].clearCount();
  }
  imu_ = begin_imu();
}

bool BoardHardware::begin_imu() {
  Wire.begin(kImuSda, kImuScl);
  Wire.beginTransmission(kImuAddress);
  Wire.write(0x6B);  // PWR_MGMT_1: wake up
  Wire.write(0x00);
  return Wire.endTransmission() == 0;
}

int16_t read_be16() {
  int high = Wire.read();
  int low = Wire.read();
  return static_cast<int16_t>((high << 8) | low);
}

bool BoardHardware::read_imu(gaitlab::ImuSample* out) {
  Wire.beginTransmission(kImuAddress);
  Wire.write(0x3B);  // ACCEL_XOUT_H: accel x y z, temperature, gyro x y z
  if (Wire.endTransmission(false) != 0 || Wire.requestFrom(kImuAddress, static_cast<uint8_t>(14)) != 14) {
    return false;
  }
  for (int k = 0; k < 3; ++k) out->accel_mg[k] = read_be16() * 1000 / 16384;  // +-2 g range
  read_be16();
  for (int k = 0; k < 3; ++k) out->gyro_ddps[k] = read_be16() * 10 / 131;  // +-250 deg/s range
  return true;
}

BluetoothSerial SerialBT;
BoardHardware hardware;
StreamLink usb_link(Serial);
StreamLink bluetooth_link(SerialBT);
gaitlab::Firmware firmware(hardware, gaitlab::default_board_config());

}  // namespace

void setup() {
  Serial.begin(kUsbBaud);
  SerialBT.begin(kBluetoothName);
  hardware.begin();
  firmware.attach(usb_link);
  firmware.attach(bluetooth_link);
  firmware.begin();
}

void loop() { firmware.poll(); }
