// Helpers shared by the firmware tests.
#pragma once

#include <string>
#include <vector>

#include "gaitlab/firmware.h"
#include "sim_hardware.h"

namespace gaitlab {
namespace testing {

// A port whose input the test fills and whose output it reads.
class BufferLink : public Link {
 public:
  int read() override { return pos_ < input.size() ? static_cast<uint8_t>(input[pos_++]) : -1; }
  void write(const char* data, size_t size) override { output.append(data, size); }
  std::string take() {
    std::string out;
    out.swap(output);
    return out;
  }
  bool drained() const { return pos_ >= input.size(); }
  std::string input, output;

 private:
  size_t pos_ = 0;
};

// A simulated board (the default build's config unless given one) on a manual clock with one port.
struct Bench {
  SimHardware hw{true};
  Firmware fw;
  BufferLink link;
  explicit Bench(const BoardConfig& config = default_board_config()) : fw(hw, config) {
    hw.set_manual_clock(true);
    fw.attach(link);
    fw.begin();
  }
  std::string send(const std::string& bytes) {
    link.input += bytes;
    do fw.poll();
    while (!link.drained());
    return link.take();
  }
  // Run the board's loop every 100 us until `t_us`.
  void run_until(uint32_t t_us) {
    for (uint32_t t = hw.micros(); t < t_us; t += 100) {
      hw.advance_to(t);
      fw.poll();
    }
    hw.advance_to(t_us);
    fw.poll();
  }
};

// The board's messages in `out`, one per `;\r\n`, without it.
inline std::vector<std::string> lines(const std::string& out) {
  std::vector<std::string> result;
  size_t start = 0;
  for (size_t end; (end = out.find(";\r\n", start)) != std::string::npos; start = end + 3) {
    result.push_back(out.substr(start, end - start));
  }
  return result;
}

}  // namespace testing
}  // namespace gaitlab
