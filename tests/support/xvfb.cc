#include "tests/support/xvfb.h"

#include <dlfcn.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <stdexcept>
#include <vector>

namespace kwsim::test {

namespace {
// Mesa's GLX vendor library and software driver, kept loaded for the life
// of the test process: when a test's X server goes away GLFW is terminated
// and would unload them, and LeakSanitizer cannot name the module of what
// they allocated once it is gone (deploy/lsan.supp names them).
void KeepGlDriversLoaded() {
  static const bool once = [] {
    for (const char* lib : {"libGLX_mesa.so.0", "/usr/lib/x86_64-linux-gnu/dri/swrast_dri.so"}) {
      dlopen(lib, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
    }
    return true;
  }();
  (void)once;
}
struct Server {
  int pid = -1;
  std::string display;
};

Server* g_server = nullptr;

void StopServer() {
  if (!g_server || g_server->pid <= 0) return;
  kill(g_server->pid, SIGTERM);
  int status = 0;
  for (int i = 0; i < 50 && waitpid(g_server->pid, &status, WNOHANG) == 0; ++i) usleep(20000);
  if (waitpid(g_server->pid, &status, WNOHANG) == 0) {
    kill(g_server->pid, SIGKILL);
    waitpid(g_server->pid, &status, 0);
  }
}

Server* StartServer() {
  KeepGlDriversLoaded();
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("Xvfb: pipe failed");
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("Xvfb: fork failed");
  if (pid == 0) {
    dup2(fds[1], 3);  // -displayfd 3: Xvfb writes its display number there
    const int devnull = open("/dev/null", O_WRONLY);
    if (devnull >= 0) {
      dup2(devnull, 1);
      dup2(devnull, 2);
    }
    std::vector<std::string> args = {"Xvfb", "-displayfd", "3", "-screen", "0", "1920x1200x24", "-nolisten", "tcp",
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
      if (n <= 0 || c == '\n') break;
      number += c;
    } else {
      waited_ms += 100;
    }
  }
  close(fds[0]);
  if (number.empty()) {
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    throw std::runtime_error("Xvfb did not start (is the xvfb package installed? deploy/kwsim.sh setup)");
  }
  auto* server = new Server{pid, ":" + number};
  setenv("DISPLAY", server->display.c_str(), 1);
  std::atexit(StopServer);
  return server;
}

}  // namespace

Xvfb::Xvfb() {
  if (!g_server) g_server = StartServer();
}

const std::string& Xvfb::display() const { return g_server->display; }

}  // namespace kwsim::test
