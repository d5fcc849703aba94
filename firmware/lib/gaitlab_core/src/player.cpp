#include <string.h>

#include "gaitlab/firmware.h"

namespace gaitlab {

Error GaitTable::begin(int32_t steps, const int32_t* servo_ids, size_t columns) {
  ready_ = false;
  steps_ = next_ = 0;
  columns_ = 0;
  if (columns < 1 || columns > static_cast<size_t>(kServoCount)) return err_columns_range;
  if (steps < 1 || steps > kMaxTableSteps) return err_steps_range;
  if (static_cast<int64_t>(steps) * static_cast<int64_t>(columns) > kMaxTableCells) {
    return err_table_too_large;
  }
  for (size_t c = 0; c < columns; ++c) {
    if (servo_ids[c] < 0 || servo_ids[c] >= kServoCount) return err_servo_id;
    for (size_t d = 0; d < c; ++d) {
      if (servo_ids[d] == servo_ids[c]) return err_servo_repeated;
    }
  }
  for (size_t c = 0; c < columns; ++c) servo_[c] = static_cast<uint8_t>(servo_ids[c]);
  steps_ = steps;
  columns_ = columns;
  return kOk;
}

Error GaitTable::rows(int32_t first, const int32_t* angles, size_t count, const BoardConfig& cfg) {
  if (columns_ == 0) return err_no_table_started;
  if (first != next_) return err_rows_out_of_order;
  if (count == 0 || count % columns_ != 0) return err_partial_rows;
  if (static_cast<int64_t>(first) + static_cast<int64_t>(count / columns_) > steps_) return err_too_many_rows;
  for (size_t i = 0; i < count; ++i) {
    int id = servo_[i % columns_];
    if (angles[i] < cfg.servo_min[id] || angles[i] > cfg.servo_max[id]) return err_outside_limits;
  }
  for (size_t i = 0; i < count; ++i) cells_[first * columns_ + i] = static_cast<uint8_t>(angles[i]);
  next_ = first + static_cast<int32_t>(count / columns_);
  return kOk;
}

Error GaitTable::end(int32_t crc) {
  if (columns_ == 0) return err_no_table_started;
  if (next_ != steps_) return err_table_incomplete;
  if (crc16(0xFFFF, cells_, static_cast<size_t>(steps_) * columns_) != crc) return err_crc_mismatch;
  ready_ = true;
  return kOk;
}

void Player::start(uint64_t now, int32_t cycles, int32_t period_us, int32_t sample_every, int32_t steps) {
  t0_ = now;
  period_ = static_cast<uint64_t>(period_us);
  sample_every_ = sample_every;
  total_ = cycles * steps;
  next_ = 0;
  late_ = 0;
  skipped_ = 0;
  jumped_ = false;
  playing_ = true;
}

int32_t Player::due(uint64_t now, bool* done) {
  *done = false;
  jumped_ = false;
  if (!playing_) return -1;
  uint64_t elapsed = now - t0_;
  // The end of the last step's period ends the play; steps not reached by then were skipped.
  if (elapsed >= static_cast<uint64_t>(total_) * period_) {
    skipped_ += total_ - next_;
    next_ = total_;
    playing_ = false;
    *done = true;
    return -1;
  }
  if (elapsed < static_cast<uint64_t>(next_) * period_) return -1;
  int32_t step = static_cast<int32_t>(elapsed / period_);  // the step the clock says, < total_
  jumped_ = step > next_;
  skipped_ += step - next_;
  // Played, but past the middle of its period: the loop is running behind.
  if (elapsed - static_cast<uint64_t>(step) * period_ > period_ / 2) ++late_;
  next_ = step + 1;
  return step;
}

}  // namespace gaitlab
