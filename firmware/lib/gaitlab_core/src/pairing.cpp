#include "gaitlab/pairing.h"

#include <stdio.h>

namespace gaitlab {

bool valid_pin(const char* pin) {
  if (!pin) return false;
  size_t n = 0;
  for (; pin[n]; ++n) {
    if (pin[n] < '0' || pin[n] > '9') return false;
  }
  return n == kPinDigits;
}

bool choose_pin(const char* flashed, const char* kept, uint32_t random, char* out) {
  const char* source = valid_pin(flashed) ? flashed : valid_pin(kept) ? kept : nullptr;
  if (source) {
    for (size_t i = 0; i <= kPinDigits; ++i) out[i] = source[i];
    return false;
  }
  snprintf(out, kPinDigits + 1, "%06lu", static_cast<unsigned long>(random % 1000000u));
  return true;
}

size_t boot_banner(char* out, size_t size, const char* board_id, const char* bt_name, const char* pin,
                   bool loop_watchdog_reset) {
  int n = snprintf(out, size, "# gaitlab-fw board %s bluetooth %s pin %s%s;\r\n", board_id, bt_name, pin,
                   loop_watchdog_reset ? " (restarted by the loop watchdog)" : "");
  if (n < 0) return 0;
  return static_cast<size_t>(n) < size ? static_cast<size_t>(n) : size - 1;
}

void PairingConfirm::request(uint32_t passkey, uint64_t now_us) {
  passkey_ = passkey;
  since_us_ = now_us;
  pending_ = true;
  armed_ = false;
}

PairingConfirm::Answer PairingConfirm::poll(bool button_down, uint64_t now_us) {
  if (!pending_) return kIdle;
  if (now_us - since_us_ > static_cast<uint64_t>(kWindowMs) * 1000u) {
    pending_ = false;
    return kReject;
  }
  if (!button_down) {
    armed_ = true;
    return kWaiting;
  }
  if (!armed_) return kWaiting;  // held since before the request: not a press
  pending_ = false;
  return kAccept;
}

size_t PairingConfirm::prompt(char* out, size_t size) const {
  int n = snprintf(out, size,
                   "# pair request: passkey %06lu - press button 0 within %lu s if the computer shows the same;\r\n",
                   static_cast<unsigned long>(passkey_ % 1000000u), static_cast<unsigned long>(kWindowMs / 1000u));
  if (n < 0) return 0;
  return static_cast<size_t>(n) < size ? static_cast<size_t>(n) : size - 1;
}

}  // namespace gaitlab
