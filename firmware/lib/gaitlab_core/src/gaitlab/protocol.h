// The gaitlab robot protocol: the one definition of the command table.
//
// Wire format (compatible with CmdMessenger): `cmd,arg,...;` as readable text, `,` between
// fields, `;` after each command, `/` escapes the next byte. `cmd` is the command id below
// (the board also accepts the name, for typing in a serial monitor). The board ends each of
// its messages with `;\r\n` so a serial monitor shows one per line.
//
// The Python side (gaitlab.plugins.robots.serial.protocol) carries a copy of this table; a
// test parses this header and fails if the two differ. Keep one entry per line.
//
// Argument specs: `i` an integer, `s` a text field, a trailing `*` "then any number of
// integers". Direction: HOST commands are sent by the host, BOARD by the board.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace gaitlab {

static const char kFirmwareName[] = "gaitlab-fw";
static const int32_t kProtocolVersion = 2;  // 2: set_limits

static const size_t kMaxMessage = 250;      // bytes between separators, escapes included
static const size_t kMaxFields = 128;       // fields in one message
static const int kServoCount = 10;          // servo mounts on the board (ids 0-9)
static const int kLedCount = 3;             // ids 0-2
static const int kButtonCount = 2;          // ids 0-1
static const int kEncoderCount = 2;         // 0 = left wheel, 1 = right wheel
static const int32_t kMaxTableSteps = 1000;
static const int32_t kMaxTableCells = 6000; // steps x servos; 200 x 6 needs 1200
static const int32_t kMinWatchdogMs = 100;
static const int32_t kMaxWatchdogMs = 60000;
static const int32_t kDefaultWatchdogMs = 1000;
static const int32_t kMinStepPeriodUs = 1000;
static const int32_t kMaxStepPeriodUs = 10000000;

// X(id, name, args, direction, description)
#define GAITLAB_COMMANDS(X) \
  X(0, error, "is", BOARD, "a command was refused and not executed: its id (-1 if unknown) and why") \
  X(1, hello, "", HOST, "test the link; answered with hello_return") \
  X(2, hello_return, "", BOARD, "reply to hello") \
  X(3, set_servo, "ii", HOST, "servo id 0-9, angle 0-180 within the board's limits; no reply") \
  X(4, set_led, "ii", HOST, "led id 0-2, value 0 or 1; no reply") \
  X(5, get_button, "i", HOST, "button id 0-1; answered with button_return") \
  X(6, button_return, "i", BOARD, "button state 0 or 1") \
  X(7, get_pot, "", HOST, "answered with pot_return") \
  X(8, pot_return, "i", BOARD, "potentiometer 0-255") \
  X(9, get_encoder, "i", HOST, "encoder id 0 (left) or 1 (right); answered with encoder_return") \
  X(10, encoder_return, "i", BOARD, "count since the last reset_encoders") \
  X(11, identify, "", HOST, "answered with identify_return") \
  X(12, identify_return, "siiii", BOARD, "firmware name, protocol version, servos, max table cells, imu fitted 0/1") \
  X(13, ack, "i*", BOARD, "the id of the command carried out, then its results") \
  X(14, table_begin, "i*", HOST, "steps, then the servo id of each column; answered with ack") \
  X(15, table_rows, "i*", HOST, "first step, then whole rows of angles; answered with ack(next step)") \
  X(16, table_end, "i", HOST, "CRC-16/CCITT-FALSE of all angles in row order; answered with ack(steps)") \
  X(17, play, "iii", HOST, "cycles, step period us, sample every n steps; ack, then samples, then play_done") \
  X(18, sample, "iiii", BOARD, "t us since play start, step index, left count, right count") \
  X(19, play_done, "iiiii", BOARD, "t us, steps played, left count, right count, steps played late; then rest pose") \
  X(20, stop, "", HOST, "stop playing and go to the rest pose; answered with ack") \
  X(21, rest, "", HOST, "go to the rest pose (legs lifted); answered with ack") \
  X(22, set_rest, "ii", HOST, "servo id, rest angle within the servo's limits; answered with ack") \
  X(23, reset_encoders, "", HOST, "zero both encoder counts; answered with ack") \
  X(24, get_imu, "", HOST, "answered with imu_return, or error when no IMU is fitted") \
  X(25, imu_return, "iiiiii", BOARD, "accel x y z in mg, gyro x y z in 0.1 deg/s") \
  X(26, set_watchdog, "i", HOST, "host-silence timeout in ms (100-60000); answered with ack") \
  X(27, ping, "", HOST, "feeds the watchdog while a table plays; no reply") \
  X(28, watchdog_fired, "i", BOARD, "the host was silent this many ms while servos were driven; now at rest") \
  X(29, set_limits, "iii", HOST, "servo id, min and max angle inside the board's compiled limits and around its rest angle; answered with ack")

enum Command : int32_t {
#define GAITLAB_ENUM(id, name, args, dir, help) cmd_##name = id,
  GAITLAB_COMMANDS(GAITLAB_ENUM)
#undef GAITLAB_ENUM
  kCommandCount
};

enum Direction { HOST, BOARD };

struct CommandInfo {
  int32_t id;
  const char* name;
  const char* args;
  Direction direction;
};

// The command table as data, indexed by id.
extern const CommandInfo kCommands[kCommandCount];

// The command with this name, or -1.
int32_t command_by_name(const char* name);

}  // namespace gaitlab
