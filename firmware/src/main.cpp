// ESP32 entry: the robot control board's pins and libraries behind gaitlab::Hardware.
//
// Everything the board decides (protocol, gait player, watchdogs, limits, pairing rules) lives
// in the portable core (lib/gaitlab_core); this file only maps it onto the ESP32. The host
// build compiles it against stand-ins for the Arduino calls it uses (host/arduino/).
#include <Arduino.h>
#include <BluetoothSerial.h>
#include <ESP32Encoder.h>
#include <ESP32Servo.h>
#include <Preferences.h>
#include <Wire.h>
#include <esp_system.h>
#include <esp_task_wdt.h>

#include "gaitlab/firmware.h"
#include "gaitlab/pairing.h"

// Set the pairing PIN at flashing with build_flags = -DGAITLAB_BT_PIN=\"482913\" (six digits);
// without it each board draws its own at first boot.
#ifndef GAITLAB_BT_PIN
#define GAITLAB_BT_PIN ""
#endif

namespace {

// Pin map: see README.md "Pins". No input that something drives at reset sits on a strapping
// pin (0, 2, 5, 12, 15): those carry only outputs that float at reset (LEDs, a servo signal).
const int kServoPins[gaitlab::kServoCount] = {13, 16, 17, 18, 19, 23, 25, 32, 33, 15};
const int kLedPins[gaitlab::kLedCount] = {2, 12, 5};
const int kButtonPins[gaitlab::kButtonCount] = {34, 35};  // input-only, external pull-ups
const int kPotPin = 36;                                   // ADC1: ADC2 is unusable with Bluetooth on
const int kEncoderPins[gaitlab::kEncoderCount][2] = {{14, 4}, {26, 27}};
const int kImuSda = 21, kImuScl = 22;
const uint8_t kImuAddress = 0x68;  // MPU-6050
const long kUsbBaud = 115200;
const char kBluetoothName[] = "gaitlab-robot";
const int kPairButton = 0;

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
  void begin(const gaitlab::BoardConfig& config);
  uint32_t micros() override { return static_cast<uint32_t>(::micros()); }
  void write_servo(int id, int degrees) override { servo_[id].write(degrees); }
  void write_led(int id, bool on) override { digitalWrite(kLedPins[id], on ? HIGH : LOW); }
  bool read_button(int id) override { return digitalRead(kButtonPins[id]) == LOW; }  // active low
  int read_pot() override { return analogRead(kPotPin) >> 4; }                    // 12 bits -> 0-255
  // attachFullQuad counts 1600 edges a turn of the 400 P/R encoders; the protocol's counts are pulses
  int32_t read_encoder(int id) override { return gaitlab::pulses_of_edges(encoder_[id].getCount()); }
  bool read_imu(gaitlab::ImuSample* out) override;
  bool imu_fitted() override { return imu_; }
  const char* board_id() override { return id_; }
  // The ESP-IDF 4.4 task watchdog (Arduino core 2.0.x) with panic on, so it restarts the board;
  // setup() runs in the loop task, so subscribing the current task watches loop().
  void arm_loop_watchdog(uint32_t timeout_ms) override {
    esp_task_wdt_init((timeout_ms + 999) / 1000, true);
    esp_task_wdt_add(nullptr);
  }
  void feed_loop_watchdog() override { esp_task_wdt_reset(); }

 private:
  bool begin_imu();
  Servo servo_[gaitlab::kServoCount];
  ESP32Encoder encoder_[gaitlab::kEncoderCount];
  bool imu_ = false;
  char id_[13] = {};
};

void BoardHardware::begin(const gaitlab::BoardConfig& config) {
  // The factory MAC in eFuse, the same on every boot: the host files calibrated limits under it.
  uint64_t mac = ESP.getEfuseMac();
  for (int i = 0; i < 6; ++i) snprintf(id_ + 2 * i, 3, "%02x", static_cast<unsigned>((mac >> (8 * i)) & 0xff));
  for (int t = 0; t < 4; ++t) ESP32PWM::allocateTimer(t);
  for (int id = 0; id < gaitlab::kServoCount; ++id) {
    servo_[id].setPeriodHertz(50);
    servo_[id].attach(kServoPins[id], config.pulse_min_us[id], config.pulse_max_us[id]);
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
const gaitlab::BoardConfig board_config = gaitlab::default_board_config();
gaitlab::Firmware firmware(hardware, board_config);
gaitlab::PairingConfirm pairing;
char pin[gaitlab::kPinDigits + 1] = {};
volatile uint32_t requested_passkey = 0;  // set by the Bluetooth task, taken by loop()
volatile bool pair_requested = false;

// The PIN set at flashing, else the one kept in flash since this board's first boot.
void load_pin() {
  Preferences store;
  store.begin("gaitlab", false);
  char kept[gaitlab::kPinDigits + 1] = {};
  store.getString("bt_pin", kept, sizeof kept);
  if (gaitlab::choose_pin(GAITLAB_BT_PIN, kept, esp_random(), pin)) store.putString("bt_pin", pin);
  store.end();
}

void print_line(const char* text, size_t size) { Serial.write(reinterpret_cast<const uint8_t*>(text), size); }

void begin_bluetooth() {
  SerialBT.enableSSP();  // numeric comparison, answered with button 0 (gaitlab::PairingConfirm)
  SerialBT.onConfirmRequest([](uint32_t passkey) {
    requested_passkey = passkey;
    pair_requested = true;
  });
  SerialBT.setPin(pin);  // legacy pairing hosts
  SerialBT.begin(kBluetoothName);
}

// A pairing request waits for button 0 (LED 0 lit meanwhile), in the loop, never blocking it.
void answer_pairing() {
  uint64_t now = firmware.now();
  if (pair_requested) {
    pair_requested = false;
    pairing.request(requested_passkey, now);
    char line[128];
    print_line(line, pairing.prompt(line, sizeof line));
    hardware.write_led(0, true);
  }
  gaitlab::PairingConfirm::Answer answer = pairing.poll(hardware.read_button(kPairButton), now);
  if (answer == gaitlab::PairingConfirm::kAccept || answer == gaitlab::PairingConfirm::kReject) {
    SerialBT.confirmReply(answer == gaitlab::PairingConfirm::kAccept);
    hardware.write_led(0, false);
  }
}

}  // namespace

void setup() {
  Serial.begin(kUsbBaud);
  hardware.begin(board_config);
  load_pin();
  begin_bluetooth();
  firmware.attach(usb_link);
  firmware.attach(bluetooth_link);
  firmware.begin();  // rest pose, loop watchdog armed
  char banner[160];
  print_line(banner, gaitlab::boot_banner(banner, sizeof banner, hardware.board_id(), kBluetoothName, pin,
                                          esp_reset_reason() == ESP_RST_TASK_WDT));
}

void loop() {
  firmware.poll();
  answer_pairing();
}
