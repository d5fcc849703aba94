// Bluetooth pairing: a 6-digit PIN per board, and Secure Simple Pairing confirmed at the board.
//
// Bluetooth serial that pairs with anyone in range lets anyone drive the servos. Hosts that use
// legacy pairing must type this board's PIN: the one set at flashing (build flag
// GAITLAB_BT_PIN), else one the board drew at its first boot and keeps in flash. Hosts that use
// Secure Simple Pairing (every current one) show a 6-digit passkey; the board prints the same
// passkey on USB serial and accepts only when its button 0 is pressed within 30 s, so only
// someone at the robot can pair it. Both are printed on USB serial (see firmware/README.md).
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace gaitlab {

static const size_t kPinDigits = 6;

// True for exactly six decimal digits.
bool valid_pin(const char* pin);

// The PIN to pair with, into `out` (7 bytes): `flashed` when valid, else `kept` (chosen at an
// earlier boot) when valid, else six digits drawn from `random` (the caller keeps them).
// Returns true when the PIN is the new random one (so the caller stores it).
bool choose_pin(const char* flashed, const char* kept, uint32_t random, char* out);

// The line the board prints on USB serial at boot: `# gaitlab-fw ...;` ends with `;` so the
// host's decoder takes it (and any boot ROM text before it) as one message without a command
// id, and ignores it. Returns the length written (truncated to fit `size`).
size_t boot_banner(char* out, size_t size, const char* board_id, const char* bt_name, const char* pin,
                   bool loop_watchdog_reset);

// SSP numeric comparison answered at the board: a request opens a 30 s window; a press of
// button 0 that starts inside it (a button already down must be released first) accepts it,
// the end of the window rejects it.
class PairingConfirm {
 public:
  static const uint32_t kWindowMs = 30000;
  enum Answer { kIdle, kWaiting, kAccept, kReject };

  void request(uint32_t passkey, uint64_t now_us);
  // Call every loop pass with button 0's state; kAccept or kReject is returned once.
  Answer poll(bool button_down, uint64_t now_us);
  bool pending() const { return pending_; }
  uint32_t passkey() const { return passkey_; }
  // The USB line announcing a request (`# pair request ...;`).
  size_t prompt(char* out, size_t size) const;

 private:
  uint32_t passkey_ = 0;
  uint64_t since_us_ = 0;
  bool pending_ = false;
  bool armed_ = false;  // the button was seen up since the request
};

}  // namespace gaitlab
