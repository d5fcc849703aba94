// gaitlab-sim: the portable firmware on a pseudo-terminal with a simulated board.
//
//   gaitlab-sim [--link PATH] [--trace FILE] [--no-imu] [--rx-delay-ms MAX] [--control FIFO] [--wire FILE]
//               [--board-id ID] [--rx-buffer BYTES]
//
// --rx-delay-ms holds each chunk the host writes for a random 0..MAX ms (in order) before the
// board sees it: the latency jitter of a Bluetooth SPP link, for timing benchmarks.
// --control makes FIFO a named pipe through which a test (or a person with echo) works the
// simulated board's buttons, one command a line: `press N` holds button N (0-1) down, `release N`
// lets it go; `hang MS` stops the board's loop for MS ms (a blocked write, a stuck driver): past
// the loop watchdog's timeout the firmware restarts, as the ESP32's task watchdog restarts the
// board. --board-id sets the id identify reports (the host files calibrated limits under it).
// --rx-buffer bounds the bytes received and not yet read by the firmware (512 by default, the
// ESP32 Bluetooth stack's receive queue): bytes past it are dropped, as a UART drops them.
// --wire logs every message the board receives (`>`) and sends (`<`), and every
// control command (`*`), one a line after the CLOCK_MONOTONIC time in seconds (the clock of
// Python's time.monotonic() on Linux): `12.345678 > 21;`; a restarted simulator appends to FILE.
// Prints `pty /dev/pts/N` once ready; --link also makes PATH a symlink to that terminal, so a
// restarted simulator is found at the same path. The host opens it with pyserial like a
// USB or Bluetooth port (the baud rate is accepted and ignored).
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <deque>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <utility>

#include "gaitlab/firmware.h"
#include "sim_hardware.h"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

double monotonic_s() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

// --wire: the messages on the link as the board sees them, cut at each unescaped ';'.
class WireLog {
 public:
  explicit WireLog(FILE* file) : file_(file) {}
  void host_byte(unsigned char byte) { add(&host_, &host_escaped_, byte, '>'); }
  void board_bytes(const char* data, size_t size) {
    for (size_t i = 0; i < size; ++i) add(&board_, &board_escaped_, static_cast<unsigned char>(data[i]), '<');
  }
  void event(const std::string& text) { line('*', text); }

 private:
  void add(std::string* pending, bool* escaped, unsigned char byte, char direction) {
    if (!*escaped && pending->empty() && (byte == '\r' || byte == '\n')) return;  // the board's line ends
    if (byte >= 0x20 && byte < 0x7f) {
      pending->push_back(static_cast<char>(byte));
    } else {
      char hex[8];
      snprintf(hex, sizeof hex, "\\x%02x", byte);
      pending->append(hex);
    }
    bool end = !*escaped && byte == ';';
    *escaped = !*escaped && byte == '/';
    if (end || pending->size() > 4096) {
      line(direction, *pending);
      pending->clear();
    }
  }
  void line(char direction, const std::string& text) {
    fprintf(file_, "%.6f %c %s\n", monotonic_s(), direction, text.c_str());
    fflush(file_);
  }

  FILE* file_;
  std::string host_, board_;
  bool host_escaped_ = false, board_escaped_ = false;
};

// --control: a named pipe of `press N` / `release N` lines working the simulated buttons.
class Control {
 public:
  Control(gaitlab::SimHardware& hw, WireLog* wire, std::function<void(int)> hang)
      : hw_(hw), wire_(wire), hang_(std::move(hang)) {}
  bool open(const std::string& path) {
    path_ = path;
    unlink(path.c_str());
    if (mkfifo(path.c_str(), 0600) != 0) return false;
    read_fd_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK);
    // Our own writer keeps the pipe open between the test's writes: no end of file, no POLLHUP.
    write_fd_ = ::open(path.c_str(), O_WRONLY | O_NONBLOCK);
    return read_fd_ >= 0 && write_fd_ >= 0;
  }
  int fd() const { return read_fd_; }
  void poll() {
    if (read_fd_ < 0) return;
    char chunk[256];
    ssize_t n;
    while ((n = ::read(read_fd_, chunk, sizeof chunk)) > 0) {
      for (ssize_t i = 0; i < n; ++i) {
        if (chunk[i] != '\n') {
          if (pending_.size() < 256) pending_.push_back(chunk[i]);
          continue;
        }
        execute(pending_);
        pending_.clear();
      }
    }
  }
  void close() {
    if (read_fd_ >= 0) ::close(read_fd_);
    if (write_fd_ >= 0) ::close(write_fd_);
    if (!path_.empty()) unlink(path_.c_str());
  }

 private:
  void execute(std::string text) {
    while (!text.empty() && (text.back() == '\r' || text.back() == ' ')) text.pop_back();
    if (text.empty()) return;
    char verb[16] = {};
    int id = -1;
    char extra = 0;
    bool parsed = sscanf(text.c_str(), "%15s %d %c", verb, &id, &extra) == 2;
    bool press = strcmp(verb, "press") == 0, release = strcmp(verb, "release") == 0;
    bool hang = strcmp(verb, "hang") == 0;
    if (parsed && hang && id > 0 && id <= 60000) {
      if (wire_) wire_->event(text);
      hang_(id);
      return;
    }
    if (!parsed || !(press || release) || id < 0 || id >= gaitlab::kButtonCount) {
      fprintf(stderr, "gaitlab-sim: control: %s: expected `press N` or `release N` with N 0-%d, or `hang MS` "
              "with MS 1-60000\n", text.c_str(), gaitlab::kButtonCount - 1);
      return;
    }
    hw_.press(id, press);
    if (wire_) wire_->event(text);
  }

  gaitlab::SimHardware& hw_;
  WireLog* wire_;
  std::function<void(int)> hang_;
  std::string path_, pending_;
  int read_fd_ = -1, write_fd_ = -1;
};

// The master side of the pty. Reads never block; a write that cannot go out within 50 ms is
// dropped, as a UART drops bytes nobody reads. Received bytes wait in a buffer of `capacity`
// bytes until the firmware reads them; what arrives while it is full is dropped, as a UART's
// FIFO or the Bluetooth stack's queue drops it, so a flood costs the board nothing but the
// flooded bytes.
class PtyLink : public gaitlab::Link {
 public:
  PtyLink(int fd, gaitlab::Hardware& clock, uint32_t max_delay_us, size_t capacity, WireLog* wire)
      : fd_(fd), clock_(clock), max_delay_us_(max_delay_us), capacity_(capacity), wire_(wire) {}
  int read() override {
    unsigned char chunk[512];
    ssize_t n = ::read(fd_, chunk, sizeof chunk);
    uint32_t now = clock_.micros();
    if (n > 0) {
      uint32_t due = now + (max_delay_us_ ? rng_() % max_delay_us_ : 0);
      if (!pending_.empty() && static_cast<int32_t>(due - last_due_) < 0) due = last_due_;  // keep order
      last_due_ = due;
      for (ssize_t i = 0; i < n; ++i) {
        if (pending_.size() < capacity_) pending_.push_back({due, chunk[i]});
        else ++dropped_;
      }
    }
    if (dropped_ && pending_.size() < capacity_ / 2) report_dropped();
    if (pending_.empty() || static_cast<int32_t>(now - pending_.front().due) < 0) return -1;
    int byte = pending_.front().byte;
    pending_.pop_front();
    if (wire_) wire_->host_byte(static_cast<unsigned char>(byte));
    return byte;
  }
  void write(const char* data, size_t size) override {
    if (wire_) wire_->board_bytes(data, size);
    // Bounded in total (a pty can report POLLOUT and still refuse the write), so a host that
    // stops reading costs the loop at most 50 ms per message and never wedges it.
    uint32_t start = clock_.micros();
    while (size > 0 && clock_.micros() - start < 50000) {
      ssize_t n = ::write(fd_, data, size);
      if (n > 0) {
        data += n;
        size -= static_cast<size_t>(n);
        continue;
      }
      if (n < 0 && errno != EAGAIN && errno != EINTR) return;
      pollfd p = {fd_, POLLOUT, 0};
      poll(&p, 1, 5);
    }
  }

 private:
  struct Byte {
    uint32_t due;
    unsigned char byte;
  };
  void report_dropped() {
    if (wire_) wire_->event("dropped " + std::to_string(dropped_) + " bytes: receive buffer full");
    dropped_ = 0;
  }

  int fd_;
  gaitlab::Hardware& clock_;
  uint32_t max_delay_us_;
  size_t capacity_;
  size_t dropped_ = 0;
  WireLog* wire_;
  uint32_t last_due_ = 0;
  std::deque<Byte> pending_;
  std::minstd_rand rng_{12345};
};

int open_pty(std::string* slave_path, int* slave_fd) {
  int master = posix_openpt(O_RDWR | O_NOCTTY);
  if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) return -1;
  *slave_path = ptsname(master);
  // Holding the slave open keeps the master readable while no host is connected.
  *slave_fd = open(slave_path->c_str(), O_RDWR | O_NOCTTY);
  termios tio;
  tcgetattr(*slave_fd, &tio);
  cfmakeraw(&tio);
  tcsetattr(*slave_fd, TCSANOW, &tio);
  fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
  return master;
}

bool valid_board_id(const std::string& id) {
  if (id.empty() || id.size() > 32) return false;
  for (char c : id) {
    bool ok = (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '-' || c == '_';
    if (!ok) return false;
  }
  return true;
}

bool publish_link(const std::string& link, const std::string& target) {
  std::string tmp = link + ".tmp";
  unlink(tmp.c_str());
  return symlink(target.c_str(), tmp.c_str()) == 0 && rename(tmp.c_str(), link.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string link, trace, control, wire, board_id = "sim000000001";
  bool imu = true;
  uint32_t rx_delay_us = 0;
  long rx_buffer = 512;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--link" && i + 1 < argc) link = argv[++i];
    else if (arg == "--trace" && i + 1 < argc) trace = argv[++i];
    else if (arg == "--no-imu") imu = false;
    else if (arg == "--rx-delay-ms" && i + 1 < argc) rx_delay_us = static_cast<uint32_t>(atof(argv[++i]) * 1000);
    else if (arg == "--control" && i + 1 < argc) control = argv[++i];
    else if (arg == "--wire" && i + 1 < argc) wire = argv[++i];
    else if (arg == "--board-id" && i + 1 < argc) board_id = argv[++i];
    else if (arg == "--rx-buffer" && i + 1 < argc) rx_buffer = atol(argv[++i]);
    else {
      fprintf(stderr, "usage: gaitlab-sim [--link PATH] [--trace FILE] [--no-imu] [--rx-delay-ms MAX] "
              "[--control FIFO] [--wire FILE] [--board-id ID] [--rx-buffer BYTES]\n");
      return 2;
    }
  }
  if (!valid_board_id(board_id)) {
    fprintf(stderr, "gaitlab-sim: --board-id %s: give 1-32 letters, digits, '-' or '_'\n", board_id.c_str());
    return 2;
  }
  if (rx_buffer < 64 || rx_buffer > 1 << 20) {
    fprintf(stderr, "gaitlab-sim: --rx-buffer %ld: give 64-1048576 bytes\n", rx_buffer);
    return 2;
  }
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  signal(SIGPIPE, SIG_IGN);
  std::string slave;
  int slave_fd = -1;
  int master = open_pty(&slave, &slave_fd);
  if (master < 0) {
    perror("gaitlab-sim: cannot open a pseudo-terminal");
    return 1;
  }
  if (!link.empty() && !publish_link(link, slave)) {
    fprintf(stderr, "gaitlab-sim: cannot create the link %s: %s\n", link.c_str(), strerror(errno));
    return 1;
  }
  FILE* trace_file = trace.empty() ? nullptr : fopen(trace.c_str(), "w");
  FILE* wire_file = wire.empty() ? nullptr : fopen(wire.c_str(), "a");  // a restarted simulator appends
  if ((!trace.empty() && !trace_file) || (!wire.empty() && !wire_file)) {
    perror("gaitlab-sim: cannot open the --trace or --wire file");
    return 1;
  }
  WireLog wire_log(wire_file);
  WireLog* wire_ptr = wire_file ? &wire_log : nullptr;
  gaitlab::SimHardware hw(imu);
  hw.trace_to(trace_file);
  hw.set_board_id(board_id);
  PtyLink port(master, hw, rx_delay_us, static_cast<size_t>(rx_buffer), wire_ptr);
  std::unique_ptr<gaitlab::Firmware> firmware;
  auto boot = [&]() {
    firmware.reset(new gaitlab::Firmware(hw, gaitlab::default_board_config()));
    firmware->attach(port);
    firmware->begin();
  };
  // A loop pass that hangs: nothing runs meanwhile; past the loop watchdog's timeout the board
  // restarts, as the ESP32's task watchdog restarts it.
  auto hang = [&](int ms) {
    const timespec pause = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&pause, nullptr);
    if (!hw.loop_watchdog_expired()) return;
    if (wire_ptr) wire_ptr->event("reset: loop watchdog");
    boot();
  };
  Control buttons(hw, wire_ptr, hang);
  if (!control.empty() && !buttons.open(control)) {
    fprintf(stderr, "gaitlab-sim: cannot make the control pipe %s: %s\n", control.c_str(), strerror(errno));
    return 1;
  }
  boot();
  printf("pty %s\n", slave.c_str());
  fflush(stdout);
  const timespec wait = {0, 200000};  // 0.2 ms: the loop's timing resolution
  while (!g_stop) {
    pollfd p[2] = {{master, POLLIN, 0}, {buttons.fd(), POLLIN, 0}};  // a negative fd is skipped
    ppoll(p, 2, &wait, nullptr);
    buttons.poll();
    hw.step_plant();
    firmware->poll();
    if (trace_file) fflush(trace_file);
  }
  buttons.close();
  if (trace_file) fclose(trace_file);
  if (wire_file) fclose(wire_file);
  if (!link.empty()) unlink(link.c_str());
  close(slave_fd);
  close(master);
  return 0;
}
