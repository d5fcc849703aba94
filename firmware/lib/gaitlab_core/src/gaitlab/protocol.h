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
// 2: set_limits. 3: error codes, skipped steps (sample, play_done), board id (identify),
// get_limits.
static const int32_t kProtocolVersion = 3;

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
  X(0, error, "iis", BOARD, "a command was refused and not executed: its id (-1 if unknown), the error code and why") \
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
  X(12, identify_return, "siiiis", BOARD, "firmware name, protocol version, servos, max table cells, imu fitted 0/1, board id") \
  X(13, ack, "i*", BOARD, "the id of the command carried out, then its results") \
  X(14, table_begin, "i*", HOST, "steps, then the servo id of each column; answered with ack") \
  X(15, table_rows, "i*", HOST, "first step, then whole rows of angles; answered with ack(next step)") \
  X(16, table_end, "i", HOST, "CRC-16/CCITT-FALSE of all angles in row order; answered with ack(steps)") \
  X(17, play, "iii", HOST, "cycles, step period us, sample every n steps; ack, then samples, then play_done") \
  X(18, sample, "iiiii", BOARD, "t us since play start, step index, left count, right count, steps skipped so far") \
  X(19, play_done, "iiiiii", BOARD, "t us, steps played, left count, right count, steps played late, steps skipped; then rest pose") \
  X(20, stop, "", HOST, "stop playing and go to the rest pose; answered with ack") \
  X(21, rest, "", HOST, "go to the rest pose (legs lifted); answered with ack") \
  X(22, set_rest, "ii", HOST, "servo id, rest angle within the servo's limits; answered with ack") \
  X(23, reset_encoders, "", HOST, "zero both encoder counts; answered with ack") \
  X(24, get_imu, "", HOST, "answered with imu_return, or error when no IMU is fitted") \
  X(25, imu_return, "iiiiii", BOARD, "accel x y z in mg, gyro x y z in 0.1 deg/s") \
  X(26, set_watchdog, "i", HOST, "host-silence timeout in ms (100-60000); answered with ack") \
  X(27, ping, "", HOST, "feeds the watchdog while a table plays; no reply") \
  X(28, watchdog_fired, "i", BOARD, "the host was silent this many ms while servos were driven; now at rest") \
  X(29, set_limits, "iii", HOST, "servo id, min and max angle inside the board's compiled limits and around its rest angle; answered with ack") \
  X(30, get_limits, "i", HOST, "servo id; answered with ack(id, min, max, compiled min, compiled max)")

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

// Why a command was refused: the code the error message carries (the host acts on codes, never
// on the text). LINE errors mean the bytes were damaged on the way (a retry may pass); REFUSED
// ones that the command itself is wrong here and now. Keep one entry per line.
// X(code, name, kind, message)
#define GAITLAB_ERRORS(X) \
  X(1, too_long, LINE, "message too long: at most 250 bytes before ;") \
  X(2, not_printable, LINE, "malformed message: only printable text between separators") \
  X(3, bad_fields, LINE, "malformed message: too many fields or a dangling /") \
  X(4, unknown_command, LINE, "unknown command") \
  X(5, argument_count, LINE, "wrong number of arguments") \
  X(6, not_integer, LINE, "argument is not an integer") \
  X(7, busy, REFUSED, "busy playing: send stop first") \
  X(8, watchdog_range, REFUSED, "watchdog timeout must be 100-60000 ms") \
  X(9, servo_id, REFUSED, "servo id must be 0-9") \
  X(10, outside_limits, REFUSED, "angle outside the servo's limits") \
  X(11, led_id, REFUSED, "led id must be 0-2") \
  X(12, led_value, REFUSED, "led value must be 0 or 1") \
  X(13, button_id, REFUSED, "button id must be 0-1") \
  X(14, encoder_id, REFUSED, "encoder id must be 0 or 1") \
  X(15, no_imu, REFUSED, "no IMU fitted") \
  X(16, table_needs_servo, REFUSED, "table_begin needs steps and at least one servo id") \
  X(17, min_above_max, REFUSED, "min angle above max angle") \
  X(18, past_compiled, REFUSED, "limits outside the board's compiled limits") \
  X(19, rest_outside, REFUSED, "rest angle outside the new limits: set_rest inside them first") \
  X(20, no_table, REFUSED, "no table loaded: send table_begin, table_rows and table_end") \
  X(21, cycles_range, REFUSED, "cycles must be 1-1000") \
  X(22, period_range, REFUSED, "step period must be 1000-10000000 us") \
  X(23, sample_range, REFUSED, "sample every must be 1-1000") \
  X(24, columns_range, REFUSED, "columns must be 1-10 servo ids") \
  X(25, steps_range, REFUSED, "steps must be 1-1000") \
  X(26, table_too_large, REFUSED, "table too large: steps x servos must be at most 6000") \
  X(27, servo_repeated, REFUSED, "servo id repeated") \
  X(28, no_table_started, REFUSED, "no table started: send table_begin first") \
  X(29, rows_out_of_order, LINE, "rows out of order: first step must equal the ack of the last rows") \
  X(30, partial_rows, REFUSED, "rows must hold whole rows of angles") \
  X(31, too_many_rows, REFUSED, "more rows than steps") \
  X(32, table_incomplete, REFUSED, "table incomplete: rows missing") \
  X(33, crc_mismatch, LINE, "table CRC mismatch")

enum Error : int32_t {
  kOk = 0,
#define GAITLAB_ERROR_ENUM(code, name, kind, message) err_##name = code,
  GAITLAB_ERRORS(GAITLAB_ERROR_ENUM)
#undef GAITLAB_ERROR_ENUM
};

enum ErrorKind { LINE, REFUSED };

// The message of an error code ("" for kOk or an unknown code).
const char* error_message(Error code);

// The command table as data, indexed by id.
extern const CommandInfo kCommands[kCommandCount];

// The command with this name, or -1.
int32_t command_by_name(const char* name);

}  // namespace gaitlab
