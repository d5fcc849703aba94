#include "gaitlab/firmware.h"

#include <string.h>

namespace gaitlab {

Firmware::Firmware(Hardware& hw, const BoardConfig& config) : hw_(hw), compiled_(config), config_(config) {
  clock_.start(hw_.micros());
}

void Firmware::attach(Link& link) {
  if (port_count_ == kMaxLinks) return;
  ports_[port_count_].link = &link;
  ports_[port_count_].framer.reset();
  ++port_count_;
}

// At boot the servos go straight to the rest pose (legs lifted, the robot on its wheels and
// caster): unpowered they would let the legs fold under the robot's weight, and after a
// restart by the loop watchdog this is where the host-silence watchdog would have put them.
void Firmware::begin() {
  clock_.start(hw_.micros());
  go_rest();
  hw_.arm_loop_watchdog(kLoopWatchdogMs);
}

void Firmware::poll() {
  hw_.feed_loop_watchdog();  // only here: a loop stuck anywhere else stops feeding it
  for (size_t i = 0; i < port_count_; ++i) {
    // Bounded, so a flooding port cannot starve the player's clock.
    for (int n = 0; n < 256; ++n) {
      int byte = ports_[i].link->read();
      if (byte < 0) break;
      receive(i, static_cast<uint8_t>(byte));
    }
  }
  tick();
}

void Firmware::receive(size_t index, uint8_t byte) {
  Port& port = ports_[index];
  switch (port.framer.push(byte)) {
    case Framer::kMessage:
      execute(port);
      break;
    case Framer::kTooLong:
      refuse(*port.link, -1, err_too_long);
      break;
    case Framer::kMalformed:
      refuse(*port.link, -1, err_not_printable);
      break;
    case Framer::kNone:
      break;
  }
}

// ----------------------------------------------------------------------------- dispatch

void Firmware::execute(Port& port) {
  if (!port.fields.split(port.framer.raw(), port.framer.size())) {
    refuse(*port.link, -1, err_bad_fields);
    return;
  }
  int32_t command = -1;
  if (!parse_int(port.fields[0], &command)) command = command_by_name(port.fields[0]);
  if (command < 0 || command >= kCommandCount || kCommands[command].direction != HOST) {
    refuse(*port.link, -1, err_unknown_command);
    return;
  }
  Args args;
  if (!check_args(port, kCommands[command], &args)) return;
  watchdog_.feed(now());
  watchdog_sink_ = port.link;
  dispatch(port, command, args);
}

bool Firmware::check_args(Port& port, const CommandInfo& info, Args* args) {
  size_t given = port.fields.count() - 1;
  size_t wanted = strlen(info.args);
  bool variadic = wanted > 0 && info.args[wanted - 1] == '*';
  if (variadic) --wanted;
  if (variadic ? given < wanted : given != wanted) {
    refuse(*port.link, info.id, err_argument_count);
    return false;
  }
  for (size_t i = 0; i < given; ++i) {
    if (!parse_int(port.fields[i + 1], &args->value[i])) {
      refuse(*port.link, info.id, err_not_integer);
      return false;
    }
  }
  args->count = given;
  return true;
}

void Firmware::dispatch(Port& port, int32_t command, const Args& a) {
  Sink& out = *port.link;
  switch (command) {
    case cmd_hello:
      Writer(out).begin(cmd_hello_return).end();
      return;
    case cmd_identify:
      Writer(out).begin(cmd_identify_return).arg(kFirmwareName).arg(kProtocolVersion).arg(kServoCount)
          .arg(kMaxTableCells).arg(hw_.imu_fitted() ? 1 : 0).arg(hw_.board_id()).end();
      return;
    case cmd_ping:
      return;
    case cmd_stop:
      player_.stop();
      go_rest();
      ack(out, command);
      return;
    case cmd_rest:
      if (player_.playing()) return refuse(out, command, err_busy);
      go_rest();
      ack(out, command);
      return;
    case cmd_set_watchdog:
      if (a.value[0] < kMinWatchdogMs || a.value[0] > kMaxWatchdogMs) {
        return refuse(out, command, err_watchdog_range);
      }
      watchdog_.set_timeout_ms(a.value[0]);
      ack(out, command, a.value[0]);
      return;
    default:
      dispatch_io(port, command, a);
  }
}

void Firmware::dispatch_io(Port& port, int32_t command, const Args& a) {
  Sink& out = *port.link;
  int32_t id = a.count > 0 ? a.value[0] : 0;
  switch (command) {
    case cmd_set_servo: {
      if (player_.playing()) return refuse(out, command, err_busy);
      Error problem = set_servo(id, a.value[1]);
      if (problem != kOk) return refuse(out, command, problem);
      watchdog_.arm(now());
      return;
    }
    case cmd_set_led:
      if (id < 0 || id >= kLedCount) return refuse(out, command, err_led_id);
      if (a.value[1] != 0 && a.value[1] != 1) return refuse(out, command, err_led_value);
      hw_.write_led(id, a.value[1] == 1);
      return;
    case cmd_get_button:
      if (id < 0 || id >= kButtonCount) return refuse(out, command, err_button_id);
      Writer(out).begin(cmd_button_return).arg(hw_.read_button(id) ? 1 : 0).end();
      return;
    case cmd_get_pot:
      Writer(out).begin(cmd_pot_return).arg(hw_.read_pot()).end();
      return;
    case cmd_get_encoder:
      if (id < 0 || id >= kEncoderCount) return refuse(out, command, err_encoder_id);
      Writer(out).begin(cmd_encoder_return).arg(encoder(id)).end();
      return;
    case cmd_reset_encoders:
      for (int e = 0; e < kEncoderCount; ++e) encoder_zero_[e] = hw_.read_encoder(e);
      ack(out, command);
      return;
    case cmd_get_imu: {
      ImuSample s;
      if (!hw_.imu_fitted() || !hw_.read_imu(&s)) return refuse(out, command, err_no_imu);
      Writer w(out);
      w.begin(cmd_imu_return);
      for (int k = 0; k < 3; ++k) w.arg(s.accel_mg[k]);
      for (int k = 0; k < 3; ++k) w.arg(s.gyro_ddps[k]);
      w.end();
      return;
    }
    case cmd_set_rest:
      if (id < 0 || id >= kServoCount) return refuse(out, command, err_servo_id);
      if (a.value[1] < config_.servo_min[id] || a.value[1] > config_.servo_max[id]) {
        return refuse(out, command, err_outside_limits);
      }
      config_.rest_pose[id] = static_cast<uint8_t>(a.value[1]);
      ack(out, command, id);
      return;
    case cmd_get_limits:
      return get_limits(out, id);
    default:
      dispatch_table(port, command, a);
  }
}

void Firmware::dispatch_table(Port& port, int32_t command, const Args& a) {
  Sink& out = *port.link;
  if (player_.playing()) return refuse(out, command, err_busy);
  Error problem = kOk;
  switch (command) {
    case cmd_table_begin:
      problem = a.count < 2 ? err_table_needs_servo : table_.begin(a.value[0], a.value + 1, a.count - 1);
      if (problem == kOk) return ack(out, command, table_.steps());
      break;
    case cmd_table_rows:
      problem = table_.rows(a.value[0], a.value + 1, a.count - 1, config_);
      if (problem == kOk) return ack(out, command, table_.next_step());
      break;
    case cmd_table_end:
      problem = table_.end(a.value[0]);
      if (problem == kOk) return ack(out, command, table_.steps());
      break;
    case cmd_play:
      problem = start_play(port, a);
      if (problem == kOk) return;
      break;
    case cmd_set_limits:  // here for the busy check: narrowing mid-play would strand table cells
      problem = set_limits(a.value[0], a.value[1], a.value[2]);
      if (problem == kOk) return ack(out, command, a.value[0]);
      break;
    default:
      problem = err_unknown_command;
  }
  refuse(out, command, problem);
}

// ----------------------------------------------------------------------------- actions

void Firmware::refuse(Sink& sink, int32_t command, Error code) {
  Writer(sink).begin(cmd_error).arg(command).arg(code).arg(error_message(code)).end();
}

void Firmware::ack(Sink& sink, int32_t command) { Writer(sink).begin(cmd_ack).arg(command).end(); }

void Firmware::ack(Sink& sink, int32_t command, int32_t value) {
  Writer(sink).begin(cmd_ack).arg(command).arg(value).end();
}

Error Firmware::set_servo(int32_t id, int32_t angle) {
  if (id < 0 || id >= kServoCount) return err_servo_id;
  if (angle < config_.servo_min[id] || angle > config_.servo_max[id]) return err_outside_limits;
  servo_[id] = angle;
  hw_.write_servo(id, angle);
  return kOk;
}

// Narrows (or widens back, up to the compiled limits) what set_servo, table_rows and set_rest
// accept for one servo. Refused rather than adjusted when the rest angle falls outside: the
// board never changes its rest pose behind the host's back, and a rest the servo may not
// reach would leave that leg where it is on stop or watchdog.
Error Firmware::set_limits(int32_t id, int32_t low, int32_t high) {
  if (id < 0 || id >= kServoCount) return err_servo_id;
  if (low > high) return err_min_above_max;
  if (low < compiled_.servo_min[id] || high > compiled_.servo_max[id]) return err_past_compiled;
  if (config_.rest_pose[id] < low || config_.rest_pose[id] > high) return err_rest_outside;
  config_.servo_min[id] = static_cast<uint8_t>(low);
  config_.servo_max[id] = static_cast<uint8_t>(high);
  // A loaded table was checked against the old limits; the host uploads one per trial anyway.
  table_.clear();
  return kOk;
}

// What a calibration needs to know: the limits enforced now and the compiled ones around them.
void Firmware::get_limits(Sink& out, int32_t id) {
  if (id < 0 || id >= kServoCount) return refuse(out, cmd_get_limits, err_servo_id);
  Writer(out).begin(cmd_ack).arg(cmd_get_limits).arg(id).arg(config_.servo_min[id]).arg(config_.servo_max[id])
      .arg(compiled_.servo_min[id]).arg(compiled_.servo_max[id]).end();
}

int32_t Firmware::encoder(int id) { return hw_.read_encoder(id) - encoder_zero_[id]; }

void Firmware::go_rest() {
  for (int id = 0; id < kServoCount; ++id) set_servo(id, config_.rest_pose[id]);
  watchdog_.disarm();
}

Error Firmware::start_play(Port& port, const Args& a) {
  if (!table_.ready()) return err_no_table;
  if (a.value[0] < 1 || a.value[0] > 1000) return err_cycles_range;
  if (a.value[1] < kMinStepPeriodUs || a.value[1] > kMaxStepPeriodUs) return err_period_range;
  if (a.value[2] < 1 || a.value[2] > 1000) return err_sample_range;
  ack(*port.link, cmd_play, table_.steps() * a.value[0]);
  player_sink_ = port.link;
  uint64_t start = now();
  for (int e = 0; e < kEncoderCount; ++e) play_zero_[e] = hw_.read_encoder(e);
  player_.start(start, a.value[0], a.value[1], a.value[2], table_.steps());
  watchdog_.arm(start);
  tick();  // step 0 goes out now, on the same clock as every later step
  return kOk;
}

void Firmware::tick() {
  uint64_t t = now();
  if (watchdog_.expired(t)) {
    int64_t silent = watchdog_.silent_ms(t);
    player_.stop();
    go_rest();
    if (watchdog_sink_) Writer(*watchdog_sink_).begin(cmd_watchdog_fired).arg(silent).end();
    return;
  }
  bool done = false;
  int32_t step = player_.due(t, &done);
  if (step >= 0) play_step(step, t);
  if (done) finish_play(t);
}

void Firmware::play_step(int32_t step, uint64_t now) {
  int32_t row = step % table_.steps();
  for (size_t c = 0; c < table_.columns(); ++c) set_servo(table_.servo(c), table_.angle(row, c));
  if (!player_.sample_due(step) || !player_sink_) return;
  Writer(*player_sink_).begin(cmd_sample).arg(static_cast<int64_t>(player_.elapsed(now))).arg(step)
      .arg(hw_.read_encoder(0) - play_zero_[0]).arg(hw_.read_encoder(1) - play_zero_[1]).arg(player_.skipped()).end();
}

void Firmware::finish_play(uint64_t now) {
  int32_t left = hw_.read_encoder(0) - play_zero_[0];
  int32_t right = hw_.read_encoder(1) - play_zero_[1];
  go_rest();
  if (!player_sink_) return;
  Writer(*player_sink_).begin(cmd_play_done).arg(static_cast<int64_t>(player_.elapsed(now)))
      .arg(player_.played()).arg(left).arg(right).arg(player_.late()).arg(player_.skipped()).end();
}

}  // namespace gaitlab
