// gaitlab-sim: the portable firmware on a pseudo-terminal with a simulated board.
//
//   gaitlab-sim [--link PATH] [--trace FILE] [--no-imu] [--rx-delay-ms MAX]
//
// --rx-delay-ms holds each chunk the host writes for a random 0..MAX ms (in order) before the
// board sees it: the latency jitter of a Bluetooth SPP link, for timing benchmarks.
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
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <deque>
#include <random>
#include <string>

#include "gaitlab/firmware.h"
#include "sim_hardware.h"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

// The master side of the pty. Reads never block; a write that cannot go out within 50 ms is
// dropped, as a UART drops bytes nobody reads.
class PtyLink : public gaitlab::Link {
 public:
  PtyLink(int fd, gaitlab::Hardware& clock, uint32_t max_delay_us)
      : fd_(fd), clock_(clock), max_delay_us_(max_delay_us) {}
  int read() override {
    unsigned char chunk[512];
    ssize_t n = ::read(fd_, chunk, sizeof chunk);
    uint32_t now = clock_.micros();
    if (n > 0) {
      uint32_t due = now + (max_delay_us_ ? rng_() % max_delay_us_ : 0);
      if (!pending_.empty() && static_cast<int32_t>(due - last_due_) < 0) due = last_due_;  // keep order
      last_due_ = due;
      for (ssize_t i = 0; i < n; ++i) pending_.push_back({due, chunk[i]});
    }
    if (pending_.empty() || static_cast<int32_t>(now - pending_.front().due) < 0) return -1;
    int byte = pending_.front().byte;
    pending_.pop_front();
    return byte;
  }
  void write(const char* data, size_t size) override {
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
  int fd_;
  gaitlab::Hardware& clock_;
  uint32_t max_delay_us_;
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

bool publish_link(const std::string& link, const std::string& target) {
  std::string tmp = link + ".tmp";
  unlink(tmp.c_str());
  return symlink(target.c_str(), tmp.c_str()) == 0 && rename(tmp.c_str(), link.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string link, trace;
  bool imu = true;
  uint32_t rx_delay_us = 0;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--link" && i + 1 < argc) link = argv[++i];
    else if (arg == "--trace" && i + 1 < argc) trace = argv[++i];
    else if (arg == "--no-imu") imu = false;
    else if (arg == "--rx-delay-ms" && i + 1 < argc) rx_delay_us = static_cast<uint32_t>(atof(argv[++i]) * 1000);
    else {
      fprintf(stderr, "usage: gaitlab-sim [--link PATH] [--trace FILE] [--no-imu] [--rx-delay-ms MAX]\n");
      return 2;
    }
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
  gaitlab::SimHardware hw(imu);
  hw.trace_to(trace_file);
  gaitlab::Firmware firmware(hw, gaitlab::default_board_config());
  PtyLink port(master, hw, rx_delay_us);
  firmware.attach(port);
  firmware.begin();
  printf("pty %s\n", slave.c_str());
  fflush(stdout);
  const timespec wait = {0, 200000};  // 0.2 ms: the loop's timing resolution
  while (!g_stop) {
    pollfd p = {master, POLLIN, 0};
    ppoll(&p, 1, &wait, nullptr);
    hw.step_plant();
    firmware.poll();
    if (trace_file) fflush(trace_file);
  }
  if (trace_file) fclose(trace_file);
  if (!link.empty()) unlink(link.c_str());
  close(slave_fd);
  close(master);
  return 0;
}
