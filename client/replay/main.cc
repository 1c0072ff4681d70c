// kwsim-replay: publishes a kwsim-record MCAP file back onto DDS with its
// original timing (or faster, slower, from an offset, paused, looped).
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <thread>

#include "client/replay/player.h"
#include "common/rt/thread_priority.h"

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

// Commands on stdin, one per line: pause, resume, seek <s>, speed <x>, quit.
void ControlLoop(kwsim::replay::Player& player, const std::atomic<bool>& done) {
  std::string pending;
  while (!done && !g_stop) {
    pollfd pfd{STDIN_FILENO, POLLIN, 0};
    if (poll(&pfd, 1, 100) <= 0) continue;
    char buf[256];
    const ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
    if (n <= 0) return;  // stdin closed: no more commands
    pending.append(buf, static_cast<size_t>(n));
    size_t nl;
    while ((nl = pending.find('\n')) != std::string::npos) {
      std::istringstream line(pending.substr(0, nl));
      pending.erase(0, nl + 1);
      std::string cmd;
      double v = 0;
      line >> cmd;
      if (cmd == "pause") {
        player.Pause();
      } else if (cmd == "resume") {
        player.Resume();
      } else if (cmd == "seek" && (line >> v)) {
        player.Seek(v);
      } else if (cmd == "speed" && (line >> v) && v >= 0.01 && v <= 1000) {
        player.SetSpeed(v);
      } else if (cmd == "quit") {
        g_stop = true;
        player.Stop();
      } else if (!cmd.empty()) {
        std::fprintf(stderr, "kwsim-replay: unknown control '%s' (pause, resume, seek <s>, speed <x>, quit)\n",
                     cmd.c_str());
        continue;
      }
      if (!cmd.empty()) std::printf("kwsim-replay: %s%s\n", cmd.c_str(), v != 0 ? (" " + std::to_string(v)).c_str() : "");
      std::fflush(stdout);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-replay: a recorded session (kwsim-record MCAP) back onto DDS"};
  std::string file, dds_config;
  kwsim::replay::PlayerOptions o;
  double linger_s = 5, status_s = 5;
  bool control = false;
  int nice = 0;
  app.add_option("file", file, "MCAP file written by kwsim-record")->required()->check(CLI::ExistingFile);
  app.add_option("--speed", o.speed, "speed factor (10: ten times faster)")->check(CLI::Range(0.01, 1000.0));
  app.add_option("--start-s", o.start_s, "start this many seconds into the recording (the state before it at once)")
      ->check(CLI::Range(0.0, 1e7));
  app.add_flag("--loop", o.loop, "start over at the end (until Ctrl-C)");
  app.add_flag("--paused", o.paused, "start paused (send 'resume' on stdin with --control-stdin)");
  app.add_flag("--control-stdin", control, "read pause / resume / seek <s> / speed <x> / quit lines from stdin");
  app.add_option("--topics", o.topics,
                 "DDS topics to publish (default: the server's outputs; naming kwsim/Command or kwsim/DeviceInput "
                 "would drive a live server on the domain)");
  app.add_option("--linger", linger_s, "seconds to stay after the end, for late joiners")->check(CLI::Range(0.0, 1e6));
  app.add_option("--status-interval", status_s, "seconds between progress lines (0: none)")->check(CLI::Range(0.0, 3600.0));
  app.add_option("--dds-config", dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");
  app.add_option("--nice", nice, "scheduling nice value (0-19)")->check(CLI::Range(0, 19));
  CLI11_PARSE(app, argc, argv);
  if (const kwsim::rt::ReniceResult rn = kwsim::rt::ReniceProcess(nice); rn.failed > 0)
    std::fprintf(stderr, "kwsim-replay: --nice %d: %s\n", nice, rn.error.c_str());
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);

  std::unique_ptr<kwsim::dds::Participant> participant;
  try {
    participant = std::make_unique<kwsim::dds::Participant>(
        kwsim::dds::ParticipantOptions{kwsim::dds::DomainFromEnv(0), dds_config, "kwsim-replay"});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-replay: DDS: %s\n", e.what());
    return 3;
  }
  std::unique_ptr<kwsim::replay::Player> player;
  try {
    player = std::make_unique<kwsim::replay::Player>(*participant, file, o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-replay: %s\n", e.what());
    return 2;
  }
  std::string topics;
  for (const auto& [t, n] : player->file_counts()) topics += " " + t + " " + std::to_string(n);
  std::printf("kwsim-replay: %s, %.2f s recorded, at %.2fx on domain %u:%s\n", file.c_str(), player->duration_s(), o.speed,
              participant->domain_id(), topics.c_str());
  std::fflush(stdout);
  std::atomic<bool> done{false};
  std::thread runner([&] {
    try {
      player->Run();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-replay: %s\n", e.what());
    }
    done = true;
  });
  std::thread controller;
  if (control) controller = std::thread([&] { ControlLoop(*player, done); });
  auto next = std::chrono::steady_clock::now();
  while (!done) {
    if (g_stop) player->Stop();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (status_s > 0 && std::chrono::steady_clock::now() >= next) {
      next = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(status_s * 1000));
      std::printf("kwsim-replay: %.2f / %.2f s%s, %llu published\n", player->position_s(), player->duration_s(),
                  player->paused() ? " (paused)" : "", static_cast<unsigned long long>(player->counts().published));
      std::fflush(stdout);
    }
  }
  runner.join();
  const kwsim::replay::PlayerCounts c = player->counts();
  std::printf("kwsim-replay: done at %.2f s: %llu published, %llu of other topics skipped, %llu undecodable, %llu over 5 ms "
              "late, %llu loops\n",
              player->position_s(), static_cast<unsigned long long>(c.published),
              static_cast<unsigned long long>(c.skipped_topics), static_cast<unsigned long long>(c.decode_errors),
              static_cast<unsigned long long>(c.late_over_5ms), static_cast<unsigned long long>(c.loops));
  std::fflush(stdout);
  const auto linger_end = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(linger_s * 1000));
  while (!g_stop && std::chrono::steady_clock::now() < linger_end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  done = true;
  if (controller.joinable()) controller.join();
  return c.decode_errors > 0 ? 1 : 0;
}
