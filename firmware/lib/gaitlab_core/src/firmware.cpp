#include "gaitlab/firmware.h"

#include <string.h>

namespace gaitlab {

Firmware::Firmware(Hardware& hw, const BoardConfig& config) : hw_(hw), compiled_(config), config_(config) {}

void Firmware::attach(Link& link) {
  if (port_count_ == kMaxLinks) return;
  ports_[port_count_].link = &link;
  ports_[port_count_].framer.reset();
  ++port_count_;
}

void Firmware::begin() { go_rest(); }

void Firmware::poll() {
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
      refuse(*port.link, -1, "message too long: at most 250 bytes before ;");
      break;
    case Framer::kMalformed:
      refuse(*port.link, -1, "malformed message: only printable text between separators");
      break;
    case Framer::kNone:
      break;
  }
}

// ----------------------------------------------------------------------------- dispatch

void Firmware::execute(Port& port) {
  if (!port.fields.split(port.framer.raw(), port.framer.size())) {
    refuse(*port.link, -1, "malformed message: too many fields or a dangling /");
    return;
  }
  int32_t command = -1;
  if (!parse_int(port.fields[0], &command)) command = command_by_name(port.fields[0]);
  if (command < 0 || command >= kCommandCount || kCommands[command].direction != HOST) {
    refuse(*port.link, -1, "unknown command");
    return;
  }
  Args args;
  if (!check_args(port, kCommands[command], &args)) return;
  watchdog_.feed(hw_.micros());
  watchdog_sink_ = port.link;
  dispatch(port, command, args);
}

bool Firmware::check_args(Port& port, const CommandInfo& info, Args* args) {
  size_t given = port.fields.count() - 1;
  size_t wanted = strlen(info.args);
  bool variadic = wanted > 0 && info.args[wanted - 1] == '*';
  if (variadic) --wanted;
  if (variadic ? given < wanted : given != wanted) {
    refuse(*port.link, info.id, "wrong number of arguments");
    return false;
  }
  for (size_t i = 0; i < given; ++i) {
    if (!parse_int(port.fields[i + 1], &args->value[i])) {
      refuse(*port.link, info.id, "argument is not an integer");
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
          .arg(kMaxTableCells).arg(hw_.imu_fitted() ? 1 : 0).end();
      return;
    case cmd_ping:
      return;
    case cmd_stop:
      player_.stop();
      go_rest();
      ack(out, command);
      return;
    case cmd_rest:
      if (player_.playing()) return refuse(out, command, "busy playing: send stop first");
      go_rest();
      ack(out, command);
      return;
    case cmd_set_watchdog:
      if (a.value[0] < kMinWatchdogMs || a.value[0] > kMaxWatchdogMs) {
        return refuse(out, command, "watchdog timeout must be 100-60000 ms");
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
      if (player_.playing()) return refuse(out, command, "busy playing: send stop first");
      const char* problem = set_servo(id, a.value[1]);
      if (problem) return refuse(out, command, problem);
      watchdog_.arm(hw_.micros());
      return;
    }
    case cmd_set_led:
      if (id < 0 || id >= kLedCount) return refuse(out, command, "led id must be 0-2");
      if (a.value[1] != 0 && a.value[1] != 1) return refuse(out, command, "led value must be 0 or 1");
      hw_.write_led(id, a.value[1] == 1);
      return;
    case cmd_get_button:
      if (id < 0 || id >= kButtonCount) return refuse(out, command, "button id must be 0-1");
      Writer(out).begin(cmd_button_return).arg(hw_.read_button(id) ? 1 : 0).end();
      return;
    case cmd_get_pot:
      Writer(out).begin(cmd_pot_return).arg(hw_.read_pot()).end();
      return;
    case cmd_get_encoder:
      if (id < 0 || id >= kEncoderCount) return refuse(out, command, "encoder id must be 0 or 1");
      Writer(out).begin(cmd_encoder_return).arg(encoder(id)).end();
      return;
    case cmd_reset_encoders:
      for (int e = 0; e < kEncoderCount; ++e) encoder_zero_[e] = hw_.read_encoder(e);
      ack(out, command);
      return;
    case cmd_get_imu: {
      ImuSample s;
      if (!hw_.imu_fitted() || !hw_.read_imu(&s)) return refuse(out, command, "no IMU fitted");
      Writer w(out);
      w.begin(cmd_imu_return);
      for (int k = 0; k < 3; ++k) w.arg(s.accel_mg[k]);
      for (int k = 0; k < 3; ++k) w.arg(s.gyro_ddps[k]);
      w.end();
      return;
    }
    case cmd_set_rest:
      if (id < 0 || id >= kServoCount) return refuse(out, command, "servo id must be 0-9");
      if (a.value[1] < config_.servo_min[id] || a.value[1] > config_.servo_max[id]) {
        return refuse(out, command, "angle outside the servo's limits");
      }
      config_.rest_pose[id] = static_cast<uint8_t>(a.value[1]);
      ack(out, command, id);
      return;
    default:
      dispatch_table(port, command, a);
  }
}

void Firmware::dispatch_table(Port& port, int32_t command, const Args& a) {
  Sink& out = *port.link;
  if (player_.playing()) return refuse(out, command, "busy playing: send stop first");
  const char* problem = nullptr;
  switch (command) {
    case cmd_table_begin:
      problem = a.count < 2 ? "table_begin needs steps and at least one servo id"
                            : table_.begin(a.value[0], a.value + 1, a.count - 1);
      if (!problem) return ack(out, command, table_.steps());
      break;
    case cmd_table_rows:
      problem = table_.rows(a.value[0], a.value + 1, a.count - 1, config_);
      if (!problem) return ack(out, command, table_.next_step());
      break;
    case cmd_table_end:
      problem = table_.end(a.value[0]);
      if (!problem) return ack(out, command, table_.steps());
      break;
    case cmd_play:
      problem = start_play(port, a);
      if (!problem) return;
      break;
    case cmd_set_limits:  // here for the busy check: narrowing mid-play would strand table cells
      problem = set_limits(a.value[0], a.value[1], a.value[2]);
      if (!problem) return ack(out, command, a.value[0]);
      break;
    default:
      problem = "unknown command";
  }
  refuse(out, command, problem);
}

// ----------------------------------------------------------------------------- actions

void Firmware::refuse(Sink& sink, int32_t command, const char* reason) {
  Writer(sink).begin(cmd_error).arg(command).arg(reason).end();
}

void Firmware::ack(Sink& sink, int32_t command) { Writer(sink).begin(cmd_ack).arg(command).end(); }

void Firmware::ack(Sink& sink, int32_t command, int32_t value) {
  Writer(sink).begin(cmd_ack).arg(command).arg(value).end();
}

const char* Firmware::set_servo(int32_t id, int32_t angle) {
  if (id < 0 || id >= kServoCount) return "servo id must be 0-9";
  if (angle < config_.servo_min[id] || angle > config_.servo_max[id]) return "angle outside the servo's limits";
  servo_[id] = angle;
  hw_.write_servo(id, angle);
  return nullptr;
}

// Narrows (or widens back, up to the compiled limits) what set_servo, table_rows and set_rest
// accept for one servo. Refused rather than adjusted when the rest angle falls outside: the
// board never changes its rest pose behind the host's back, and a rest the servo may not
// reach would leave that leg where it is on stop or watchdog.
const char* Firmware::set_limits(int32_t id, int32_t low, int32_t high) {
  if (id < 0 || id >= kServoCount) return "servo id must be 0-9";
  if (low > high) return "min angle above max angle";
  if (low < compiled_.servo_min[id] || high > compiled_.servo_max[id]) {
    return "limits outside the board's compiled limits";
  }
  if (config_.rest_pose[id] < low || config_.rest_pose[id] > high) {
    return "rest angle outside the new limits: set_rest inside them first";
  }
  config_.servo_min[id] = static_cast<uint8_t>(low);
  config_.servo_max[id] = static_cast<uint8_t>(high);
  // A loaded table was checked against the old limits; the host uploads one per trial anyway.
  table_.clear();
  return nullptr;
}

int32_t Firmware::encoder(int id) { return hw_.read_encoder(id) - encoder_zero_[id]; }

void Firmware::go_rest() {
  for (int id = 0; id < kServoCount; ++id) set_servo(id, config_.rest_pose[id]);
  watchdog_.disarm();
}

const char* Firmware::start_play(Port& port, const Args& a) {
  if (!table_.ready()) return "no table loaded: send table_begin, table_rows and table_end";
  if (a.value[0] < 1 || a.value[0] > 1000) return "cycles must be 1-1000";
  if (a.value[1] < kMinStepPeriodUs || a.value[1] > kMaxStepPeriodUs) return "step period must be 1000-10000000 us";
  if (a.value[2] < 1 || a.value[2] > 1000) return "sample every must be 1-1000";
  ack(*port.link, cmd_play, table_.steps() * a.value[0]);
  player_sink_ = port.link;
  uint32_t now = hw_.micros();
  for (int e = 0; e < kEncoderCount; ++e) play_zero_[e] = hw_.read_encoder(e);
  player_.start(now, a.value[0], a.value[1], a.value[2], table_.steps());
  watchdog_.arm(now);
  tick();  // step 0 goes out now, on the same clock as every later step
  return nullptr;
}

void Firmware::tick() {
  uint32_t now = hw_.micros();
  if (watchdog_.expired(now)) {
    uint32_t silent = watchdog_.silent_ms(now);
    player_.stop();
    go_rest();
    if (watchdog_sink_) Writer(*watchdog_sink_).begin(cmd_watchdog_fired).arg(static_cast<int32_t>(silent)).end();
    return;
  }
  bool done = false;
  int32_t step = player_.due(now, &done);
  if (step >= 0) play_step(step, now);
  if (done) finish_play(now);
}

void Firmware::play_step(int32_t step, uint32_t now) {
  int32_t row = step % table_.steps();
  for (size_t c = 0; c < table_.columns(); ++c) set_servo(table_.servo(c), table_.angle(row, c));
  if (!player_.sample_due(step) || !player_sink_) return;
  Writer(*player_sink_).begin(cmd_sample).arg(static_cast<int32_t>(player_.elapsed(now))).arg(step)
      .arg(hw_.read_encoder(0) - play_zero_[0]).arg(hw_.read_encoder(1) - play_zero_[1]).end();
}

void Firmware::finish_play(uint32_t now) {
  int32_t left = hw_.read_encoder(0) - play_zero_[0];
  int32_t right = hw_.read_encoder(1) - play_zero_[1];
  go_rest();
  if (!player_sink_) return;
  Writer(*player_sink_).begin(cmd_play_done).arg(static_cast<int32_t>(player_.elapsed(now)))
      .arg(player_.total()).arg(left).arg(right).arg(player_.late()).end();
}

}  // namespace gaitlab
