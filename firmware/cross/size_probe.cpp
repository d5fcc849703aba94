// The portable core as a board links it: one Firmware with two ports, built by firmware/ci.sh
// with a 32-bit cross compiler so its code and static RAM can be measured (and so the core is
// known to build, warning-free, for a 32-bit target). The hardware here does nothing.
#include "gaitlab/firmware.h"
#include "gaitlab/pairing.h"

namespace {

class NoHardware : public gaitlab::Hardware {
 public:
  uint32_t micros() override { return ++now_; }
  void write_servo(int, int) override {}
  void write_led(int, bool) override {}
  bool read_button(int) override { return false; }
  int read_pot() override { return 0; }
  int32_t read_encoder(int) override { return 0; }
  bool read_imu(gaitlab::ImuSample*) override { return false; }
  bool imu_fitted() override { return false; }
  const char* board_id() override { return "000000000000"; }

 private:
  uint32_t now_ = 0;
};

class NoLink : public gaitlab::Link {
 public:
  int read() override { return -1; }
  void write(const char*, size_t) override {}
};

NoHardware hardware;
NoLink usb, bluetooth;
gaitlab::Firmware firmware(hardware, gaitlab::default_board_config());
gaitlab::PairingConfirm pairing;

}  // namespace

extern "C" void gaitlab_probe_setup() {
  firmware.attach(usb);
  firmware.attach(bluetooth);
  firmware.begin();
}

extern "C" void gaitlab_probe_loop() {
  firmware.poll();
  pairing.poll(hardware.read_button(0), firmware.now());
}
