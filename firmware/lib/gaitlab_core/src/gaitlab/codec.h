// The wire codec: framing bytes into messages, splitting fields, writing replies.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "gaitlab/protocol.h"

namespace gaitlab {

static const char kFieldSeparator = ',';
static const char kCommandSeparator = ';';
static const char kEscape = '/';

// Collects bytes into one message at a time. Unlike a fixed buffer that hands over whatever
// fitted, an over-long or malformed message is reported as such at its `;` and its bytes
// are never executed.
class Framer {
 public:
  enum Event { kNone, kMessage, kTooLong, kMalformed };

  // Feed one byte; returns kMessage when a complete message is in raw()/size().
  Event push(uint8_t byte);
  const char* raw() const { return buffer_; }
  size_t size() const { return size_; }
  // True while a message is partly received.
  bool pending() const { return size_ > 0 || overflow_ || malformed_; }
  void reset();

 private:
  char buffer_[kMaxMessage + 1] = {};
  size_t size_ = 0;
  bool escaped_ = false;
  bool overflow_ = false;
  bool malformed_ = false;
  bool complete_ = false;
};

// The unescaped fields of one message.
class Fields {
 public:
  // Split a raw message (escapes still in it) at unescaped `,`. False when it has too
  // many fields or a dangling escape.
  bool split(const char* raw, size_t size);
  size_t count() const { return count_; }
  const char* operator[](size_t i) const { return field_[i]; }

 private:
  char storage_[kMaxMessage + 1] = {};
  const char* field_[kMaxFields] = {};
  size_t count_ = 0;
};

// A strict decimal int32: optional '-', digits only, in range.
bool parse_int(const char* text, int32_t* out);

// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), as Python's binascii.crc_hqx(data, 0xFFFF).
uint16_t crc16(uint16_t crc, const uint8_t* data, size_t size);

// Where a message is written: the board's serial ports, or a buffer in tests.
class Sink {
 public:
  virtual ~Sink() {}
  virtual void write(const char* data, size_t size) = 0;
};

// Builds one message and writes it to a sink at end(): `cmd,arg,...;\r\n`.
class Writer {
 public:
  explicit Writer(Sink& sink) : sink_(sink) {}
  Writer& begin(int32_t command);
  Writer& arg(int64_t value);     // board times in us outgrow 32 bits on a long play
  Writer& arg(const char* text);  // escaped
  void end();

 private:
  void put(char c);
  Sink& sink_;
  char buffer_[kMaxMessage + 8] = {};
  size_t size_ = 0;
};

}  // namespace gaitlab
