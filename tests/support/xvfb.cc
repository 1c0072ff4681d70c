#include "tests/support/xvfb.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <stdexcept>
#include <vector>

namespace kwsim::test {

Xvfb::Xvfb(int width_px, int height_px) {
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("Xvfb: pipe failed");
  const std::string screen = std::to_string(width_px) + "x" + std::to_string(height_px) + "x24";
  pid_ = fork();
  if (pid_ < 0) throw std::runtime_error("Xvfb: fork failed");
  if (pid_ == 0) {
    dup2(fds[1], 3);  // -displayfd 3: Xvfb writes its display number there
    const int devnull = open("/dev/null", O_WRONLY);
    if (devnull >= 0) {
      dup2(devnull, 1);
      dup2(devnull, 2);
    }
    std::vector<std::string> args = {"Xvfb", "-displayfd", "3", "-screen", "0", screen, "-nolisten", "tcp",
                                     "-noreset", "+extension", "GLX"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execvp("Xvfb", argv.data());
    _exit(127);
  }
  close(fds[1]);
  std::string number;
  pollfd p{fds[0], POLLIN, 0};
  for (int waited_ms = 0; waited_ms < 10000;) {
    if (poll(&p, 1, 100) > 0) {
      char c = 0;
      const ssize_t n = read(fds[0], &c, 1);
      if (n <= 0) break;
      if (c == '\n') break;
      number += c;
    } else {
      waited_ms += 100;
    }
  }
  close(fds[0]);
  if (number.empty()) {
    kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
    throw std::runtime_error("Xvfb did not start (is the xvfb package installed? deploy/kwsim.sh setup)");
  }
  display_ = ":" + number;
  if (const char* d = std::getenv("DISPLAY")) {
    had_display_ = true;
    previous_display_ = d;
  }
  setenv("DISPLAY", display_.c_str(), 1);
}

Xvfb::~Xvfb() {
  if (pid_ > 0) {
    kill(pid_, SIGTERM);
    int status = 0;
    for (int i = 0; i < 50 && waitpid(pid_, &status, WNOHANG) == 0; ++i) usleep(20000);
    if (waitpid(pid_, &status, WNOHANG) == 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status, 0);
    }
  }
  if (had_display_) {
    setenv("DISPLAY", previous_display_.c_str(), 1);
  } else {
    unsetenv("DISPLAY");
  }
}

}  // namespace kwsim::test
