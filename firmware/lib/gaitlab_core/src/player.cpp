#include <string.h>

#include "gaitlab/firmware.h"

namespace gaitlab {

const char* GaitTable::begin(int32_t steps, const int32_t* servo_ids, size_t columns) {
  ready_ = false;
  steps_ = next_ = 0;
  columns_ = 0;
  if (columns < 1 || columns > static_cast<size_t>(kServoCount)) return "columns must be 1-10 servo ids";
  if (steps < 1 || steps > kMaxTableSteps) return "steps must be 1-1000";
  if (static_cast<int64_t>(steps) * static_cast<int64_t>(columns) > kMaxTableCells) {
    return "table too large: steps x servos must be at most 6000";
  }
  for (size_t c = 0; c < columns; ++c) {
    if (servo_ids[c] < 0 || servo_ids[c] >= kServoCount) return "servo id must be 0-9";
    for (size_t d = 0; d < c; ++d) {
      if (servo_ids[d] == servo_ids[c]) return "servo id repeated";
    }
  }
  for (size_t c = 0; c < columns; ++c) servo_[c] = static_cast<uint8_t>(servo_ids[c]);
  steps_ = steps;
  columns_ = columns;
  return nullptr;
}

const char* GaitTable::rows(int32_t first, const int32_t* angles, size_t count, const BoardConfig& cfg) {
  if (columns_ == 0) return "no table started: send table_begin first";
  if (first != next_) return "rows out of order: first step must equal the ack of the last rows";
  if (count == 0 || count % columns_ != 0) return "rows must hold whole rows of angles";
  if (static_cast<int64_t>(first) + static_cast<int64_t>(count / columns_) > steps_) return "more rows than steps";
  for (size_t i = 0; i < count; ++i) {
    int id = servo_[i % columns_];
    if (angles[i] < cfg.servo_min[id] || angles[i] > cfg.servo_max[id]) return "angle outside the servo's limits";
  }
  for (size_t i = 0; i < count; ++i) cells_[first * columns_ + i] = static_cast<uint8_t>(angles[i]);
  next_ = first + static_cast<int32_t>(count / columns_);
  return nullptr;
}

const char* GaitTable::end(int32_t crc) {
  if (columns_ == 0) return "no table started: send table_begin first";
  if (next_ != steps_) return "table incomplete: rows missing";
  if (crc16(0xFFFF, cells_, static_cast<size_t>(steps_) * columns_) != crc) return "table CRC mismatch";
  ready_ = true;
  return nullptr;
}

void Player::start(uint32_t now, int32_t cycles, int32_t period_us, int32_t sample_every, int32_t steps) {
  t0_ = now;
  period_ = period_us;
  sample_every_ = sample_every;
  total_ = cycles * steps;
  next_ = 0;
  late_ = 0;
  playing_ = true;
}

int32_t Player::due(uint32_t now, bool* done) {
  *done = false;
  if (!playing_) return -1;
  uint32_t elapsed = now - t0_;
  // The step after the last one is the end of the trial: the last step had its full period.
  if (next_ == total_) {
    if (elapsed >= static_cast<uint32_t>(total_) * static_cast<uint32_t>(period_)) {
      playing_ = false;
      *done = true;
    }
    return -1;
  }
  uint32_t at = static_cast<uint32_t>(next_) * static_cast<uint32_t>(period_);
  if (elapsed < at) return -1;
  // After a stall every step is still played, one per loop pass and never two at the same
  // microsecond, so each has its own time stamp; those more than a period behind count as late.
  if (next_ > 0 && now == last_) return -1;
  if (elapsed - at > static_cast<uint32_t>(period_)) ++late_;
  last_ = now;
  return next_++;
}

}  // namespace gaitlab
