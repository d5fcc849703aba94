// The portable firmware: dispatcher, gait table and player, watchdog and servo limits.
// loop() on the board calls Firmware::poll(), which never blocks.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "gaitlab/codec.h"
#include "gaitlab/hal.h"

namespace gaitlab {

// A joint table uploaded in chunks: table_begin, table_rows..., table_end.
class GaitTable {
 public:
  Error begin(int32_t steps, const int32_t* servo_ids, size_t columns);
  Error rows(int32_t first, const int32_t* angles, size_t count, const BoardConfig& cfg);
  Error end(int32_t crc);
  // Forget the table, loaded or half uploaded (its angles were checked against old limits).
  void clear() {
    ready_ = false;
    steps_ = next_ = 0;
    columns_ = 0;
  }
  bool ready() const { return ready_; }
  int32_t steps() const { return steps_; }
  int32_t next_step() const { return next_; }
  size_t columns() const { return columns_; }
  int servo(size_t column) const { return servo_[column]; }
  int angle(int32_t step, size_t column) const { return cells_[step * columns_ + column]; }

 private:
  uint8_t cells_[kMaxTableCells] = {};
  uint8_t servo_[kServoCount] = {};
  int32_t steps_ = 0;
  int32_t next_ = 0;
  size_t columns_ = 0;
  bool ready_ = false;
};

// The board's clock in microseconds as 64 bits: micros() wraps after 71.6 minutes, and a play
// within the board's limits (1000 cycles of 1000 steps of up to 10 s) lasts far longer. Each
// reading adds the 32-bit difference since the last one, so it stays right as long as it is
// read at least once per wrap (the loop reads it every pass).
class Clock {
 public:
  void start(uint32_t raw) {
    last_ = raw;
    now_ = 0;
  }
  uint64_t update(uint32_t raw) {
    now_ += static_cast<uint32_t>(raw - last_);
    last_ = raw;
    return now_;
  }
  uint64_t now() const { return now_; }

 private:
  uint32_t last_ = 0;
  uint64_t now_ = 0;
};

// Plays a table on the board's own clock: step k is due at t0 + k * period.
//
// Late steps are skipped, never played back to back: after a stall of the loop (a blocked
// write, a slow I2C read, a flood) the player applies only the step the clock says is due now,
// so the gait keeps its phase and the servos make one move instead of a burst of every missed
// step at loop speed. Skipped steps are counted (sample, play_done) and the step reached by a
// skip is always sampled, so the host knows exactly which steps ran.
class Player {
 public:
  void start(uint64_t now, int32_t cycles, int32_t period_us, int32_t sample_every, int32_t steps);
  void stop() { playing_ = false; }
  bool playing() const { return playing_; }
  // The step due at `now` (applied once), -1 if none; sets *done when the play has ended.
  int32_t due(uint64_t now, bool* done);
  uint64_t elapsed(uint64_t now) const { return now - t0_; }
  // A sample goes out every `sample_every` steps, and for every step reached by a skip.
  bool sample_due(int32_t step) const { return step % sample_every_ == 0 || jumped_; }
  int32_t total() const { return total_; }
  int32_t played() const { return total_ - skipped_; }
  int32_t late() const { return late_; }
  int32_t skipped() const { return skipped_; }

 private:
  uint64_t t0_ = 0;
  uint64_t period_ = 0;
  int32_t sample_every_ = 1;
  int32_t total_ = 0;
  int32_t next_ = 0;
  int32_t late_ = 0;
  int32_t skipped_ = 0;
  bool jumped_ = false;
  bool playing_ = false;
};

// Armed while servos are driven; fires when the host is silent longer than the timeout.
class Watchdog {
 public:
  void feed(uint64_t now) { last_ = now; }
  void arm(uint64_t now) {
    armed_ = true;
    last_ = now;
  }
  void disarm() { armed_ = false; }
  void set_timeout_ms(int32_t ms) { timeout_us_ = static_cast<uint64_t>(ms) * 1000u; }
  bool armed() const { return armed_; }
  bool expired(uint64_t now) const { return armed_ && now - last_ > timeout_us_; }
  int64_t silent_ms(uint64_t now) const { return static_cast<int64_t>((now - last_) / 1000u); }

 private:
  uint64_t last_ = 0;
  uint64_t timeout_us_ = static_cast<uint64_t>(kDefaultWatchdogMs) * 1000u;
  bool armed_ = false;
};

class Firmware {
 public:
  static const size_t kMaxLinks = 2;
  // The loop watchdog's timeout: a loop pass that takes longer restarts the board (rest pose).
  static constexpr uint32_t kLoopWatchdogMs = 3000;

  Firmware(Hardware& hw, const BoardConfig& config);
  // Add a serial port (USB, Bluetooth); replies go back to the port a command came from.
  void attach(Link& link);
  // Go to the rest pose and arm the loop watchdog; call once from setup().
  void begin();
  // Feed the loop watchdog, read what the ports have, run what they sent, advance the player
  // and the host-silence watchdog.
  void poll();
  // Feed bytes as if they came from port `index` (tests and fuzzing).
  void receive(size_t index, uint8_t byte);
  void tick();

  bool playing() const { return player_.playing(); }
  bool watchdog_armed() const { return watchdog_.armed(); }
  int servo_angle(int id) const { return servo_[id]; }
  int servo_min(int id) const { return config_.servo_min[id]; }
  int servo_max(int id) const { return config_.servo_max[id]; }
  int rest_angle(int id) const { return config_.rest_pose[id]; }
  uint64_t now() { return clock_.update(hw_.micros()); }

 private:
  struct Port {
    Link* link;
    Framer framer;
    Fields fields;
  };
  struct Args {
    int32_t value[kMaxFields];
    size_t count;
  };

  void execute(Port& port);
  bool check_args(Port& port, const CommandInfo& info, Args* args);
  void dispatch(Port& port, int32_t command, const Args& a);
  void dispatch_io(Port& port, int32_t command, const Args& a);
  void dispatch_table(Port& port, int32_t command, const Args& a);
  void refuse(Sink& sink, int32_t command, Error code);
  void ack(Sink& sink, int32_t command);
  void ack(Sink& sink, int32_t command, int32_t value);
  Error set_servo(int32_t id, int32_t angle);
  Error set_limits(int32_t id, int32_t low, int32_t high);
  void get_limits(Sink& out, int32_t id);
  Error start_play(Port& port, const Args& a);
  void play_step(int32_t step, uint64_t now);
  void finish_play(uint64_t now);
  void go_rest();
  int32_t encoder(int id);

  Hardware& hw_;
  Clock clock_;
  const BoardConfig compiled_;  // the build's limits: set_limits narrows inside them, never past
  BoardConfig config_;          // what is enforced now: limits as set_limits left them, rest pose
  Port ports_[kMaxLinks];
  size_t port_count_ = 0;
  Sink* player_sink_ = nullptr;
  Sink* watchdog_sink_ = nullptr;
  GaitTable table_;
  Player player_;
  Watchdog watchdog_;
  int32_t encoder_zero_[kEncoderCount] = {};
  int32_t play_zero_[kEncoderCount] = {};
  int servo_[kServoCount] = {};
};

}  // namespace gaitlab
