// libFuzzer harness: arbitrary bytes into the firmware's framer, parser and dispatcher.
// Besides the sanitizers' checks it asserts the board's promises: every servo write, as it
// happens, is within the servo's compiled limits and the limits enforced at that moment;
// set_limits never widens past the compiled limits nor leaves the rest angle outside; and
// everything the board sends is a well-formed message.
#include <stdint.h>
#include <stdlib.h>

#include <string>

#include "gaitlab/firmware.h"
#include "sim_hardware.h"

namespace {

class CaptureLink : public gaitlab::Link {
 public:
  int read() override { return -1; }
  void write(const char* data, size_t size) override { out.append(data, size); }
  std::string out;
};

// The simulated board, checking each servo write against the limits in force when it is made
// (a write outside them that a later one undid would not show in the final state).
class CheckedHardware : public gaitlab::SimHardware {
 public:
  CheckedHardware(const gaitlab::BoardConfig& compiled) : SimHardware(true), compiled_(compiled) {}
  void watch(const gaitlab::Firmware* fw) { fw_ = fw; }
  void write_servo(int id, int degrees) override {
    if (id < 0 || id >= gaitlab::kServoCount) abort();
    if (degrees < compiled_.servo_min[id] || degrees > compiled_.servo_max[id]) abort();
    if (fw_ && (degrees < fw_->servo_min(id) || degrees > fw_->servo_max(id))) abort();
    SimHardware::write_servo(id, degrees);
  }

 private:
  const gaitlab::BoardConfig compiled_;
  const gaitlab::Firmware* fw_ = nullptr;
};

void check_output(const std::string& out) {
  gaitlab::Framer framer;
  gaitlab::Fields fields;
  for (char c : out) {
    gaitlab::Framer::Event e = framer.push(static_cast<uint8_t>(c));
    if (e == gaitlab::Framer::kTooLong || e == gaitlab::Framer::kMalformed) abort();
    if (e == gaitlab::Framer::kMessage && !fields.split(framer.raw(), framer.size())) abort();
  }
  if (framer.pending()) abort();  // a reply cut short
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  gaitlab::BoardConfig config = gaitlab::default_board_config();
  CheckedHardware hw(config);
  hw.set_manual_clock(true);
  gaitlab::Firmware fw(hw, config);
  hw.watch(&fw);
  CaptureLink link;
  fw.attach(link);
  fw.begin();
  uint32_t now = 0;
  for (size_t i = 0; i < size; ++i) {
    fw.receive(0, data[i]);
    if (i % 8 == 7) {
      now += 3000;  // time passes, so the player and the watchdog run too
      hw.advance_to(now);
      fw.tick();
    }
  }
  for (int id = 0; id < gaitlab::kServoCount; ++id) {
    int angle = hw.command(id);
    if (angle < config.servo_min[id] || angle > config.servo_max[id]) abort();
    if (fw.servo_min(id) < config.servo_min[id] || fw.servo_max(id) > config.servo_max[id]) abort();
    if (fw.rest_angle(id) < fw.servo_min(id) || fw.rest_angle(id) > fw.servo_max(id)) abort();
  }
  check_output(link.out);
  return 0;
}
