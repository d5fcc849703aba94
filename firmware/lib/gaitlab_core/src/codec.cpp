#include "gaitlab/codec.h"

#include <string.h>

namespace gaitlab {

#define GAITLAB_INFO(id, name, args, dir, help) {id, #name, args, dir},
const CommandInfo kCommands[kCommandCount] = {GAITLAB_COMMANDS(GAITLAB_INFO)};
#undef GAITLAB_INFO

const char* error_message(Error code) {
  switch (code) {
#define GAITLAB_ERROR_TEXT(number, name, kind, message) \
  case err_##name:                                       \
    return message;
    GAITLAB_ERRORS(GAITLAB_ERROR_TEXT)
#undef GAITLAB_ERROR_TEXT
    case kOk:
      break;
  }
  return "";
}

int32_t command_by_name(const char* name) {
  for (int32_t i = 0; i < kCommandCount; ++i) {
    if (strcmp(kCommands[i].name, name) == 0) return i;
  }
  return -1;
}

static bool printable(uint8_t byte) { return byte >= 0x20 && byte <= 0x7e; }

static bool blank(uint8_t byte) {
  return byte == ' ' || byte == '\r' || byte == '\n' || byte == '\t';
}

void Framer::reset() {
  size_ = 0;
  escaped_ = overflow_ = malformed_ = complete_ = false;
}

Framer::Event Framer::push(uint8_t byte) {
  if (complete_) {  // the previous message stayed readable until now
    size_ = 0;
    complete_ = false;
  }
  if (!pending() && !escaped_ && blank(byte)) return kNone;  // line ends between messages
  if (!escaped_ && byte == kCommandSeparator) {
    Event event = overflow_ ? kTooLong : malformed_ ? kMalformed : size_ ? kMessage : kNone;
    buffer_[size_] = '\0';
    if (event != kMessage) size_ = 0;
    complete_ = event == kMessage;
    overflow_ = malformed_ = false;
    return event;
  }
  escaped_ = !escaped_ && byte == kEscape;
  if (!printable(byte)) malformed_ = true;
  if (overflow_ || malformed_) return kNone;
  if (size_ == kMaxMessage) {
    overflow_ = true;
    size_ = 0;
    return kNone;
  }
  buffer_[size_++] = static_cast<char>(byte);
  return kNone;
}

bool Fields::split(const char* raw, size_t size) {
  count_ = 0;
  size_t out = 0;
  field_[count_++] = storage_;
  for (size_t i = 0; i < size; ++i) {
    char c = raw[i];
    if (c == kEscape) {
      if (++i == size) return false;
      storage_[out++] = raw[i];
    } else if (c == kFieldSeparator) {
      if (count_ == kMaxFields) return false;
      storage_[out++] = '\0';
      field_[count_++] = storage_ + out;
    } else {
      storage_[out++] = c;
    }
  }
  storage_[out] = '\0';
  return true;
}

bool parse_int(const char* text, int32_t* out) {
  bool negative = *text == '-';
  if (negative) ++text;
  if (*text == '\0' || strlen(text) > 10) return false;
  int64_t value = 0;
  for (; *text; ++text) {
    if (*text < '0' || *text > '9') return false;
    value = value * 10 + (*text - '0');
  }
  if (negative) value = -value;
  if (value < INT32_MIN || value > INT32_MAX) return false;
  *out = static_cast<int32_t>(value);
  return true;
}

uint16_t crc16(uint16_t crc, const uint8_t* data, size_t size) {
  for (size_t i = 0; i < size; ++i) {
    crc ^= static_cast<uint16_t>(data[i]) << 8;
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021) : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

void Writer::put(char c) {
  if (size_ < kMaxMessage) buffer_[size_++] = c;
}

Writer& Writer::begin(int32_t command) {
  size_ = 0;
  return arg(command);
}

Writer& Writer::arg(int64_t value) {
  if (size_ > 0) put(kFieldSeparator);
  char digits[20];
  int n = 0;
  // As unsigned, so the most negative value negates without overflow.
  uint64_t v = value < 0 ? 0 - static_cast<uint64_t>(value) : static_cast<uint64_t>(value);
  bool negative = value < 0;
  do {
    digits[n++] = static_cast<char>('0' + v % 10);
    v /= 10;
  } while (v > 0);
  if (negative) put('-');
  while (n > 0) put(digits[--n]);
  return *this;
}

Writer& Writer::arg(const char* text) {
  put(kFieldSeparator);
  for (; *text; ++text) {
    if (*text == kFieldSeparator || *text == kCommandSeparator || *text == kEscape) put(kEscape);
    put(*text);
  }
  return *this;
}

void Writer::end() {
  buffer_[size_++] = kCommandSeparator;
  buffer_[size_++] = '\r';
  buffer_[size_++] = '\n';
  sink_.write(buffer_, size_);
  size_ = 0;
}

}  // namespace gaitlab
