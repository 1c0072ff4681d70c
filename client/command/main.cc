// kwsim-command: sends one Command to the server (and the X-ray clients)
// and prints the reply; for X-ray shots it waits for the image and can save
// it. Exit codes: 0 accepted, 1 rejected, 2 bad arguments, 3 no answer.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "client/core/command_client.h"
#include "client/xray/carm.h"
#include "common/dds/endpoint.h"
#include "common/dds/participant.h"
#include "common/dds/topics.h"

namespace {

using namespace kwsim;
using Clock = std::chrono::steady_clock;

// "ap", "lateral", "oblique" are the IDL's views; anything else is CUSTOM.
bool ViewOf(const std::string& text, kwsim_Command* c) {
  if (text == "ap" || text == "pa") {
    c->xray_view = kwsim_XRAY_AP;
  } else if (text == "lateral") {
    c->xray_view = kwsim_XRAY_LATERAL;
  } else if (text == "oblique") {
    c->xray_view = kwsim_XRAY_OBLIQUE;
  } else {
    try {
      const xray::PoseAngles a = xray::ParsePose(text);
      c->xray_view = kwsim_XRAY_CUSTOM;
      c->carm_angles_rad[0] = a.primary_deg * M_PI / 180.0;
      c->carm_angles_rad[1] = a.secondary_deg * M_PI / 180.0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "kwsim-command: --view: %s\n", e.what());
      return false;
    }
  }
  return true;
}

int Report(const client::CommandOutcome& out, const char* what) {
  if (!out.reply) {
    std::fprintf(stderr, "kwsim-command: %s: no reply: %s\n", what, out.error.c_str());
    return 3;
  }
  if (!out.reply->accepted) {
    std::printf("kwsim-command: %s: rejected: %s\n", what, out.reply->reason.c_str());
    return 1;
  }
  std::printf("kwsim-command: %s: accepted in %.1f ms\n", what, out.reply->latency_ms);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kwsim-command: send one command to a kwsim-server session"};
  app.require_subcommand(1);
  double timeout_s = 10.0;
  std::string client_id, dds_config;
  app.add_option("--timeout", timeout_s, "seconds to wait for the server and its reply (default 10)")->check(CLI::Range(0.1, 600.0));
  app.add_option("--client-id", client_id, "this client's id (default kwsim-command-<host>-<pid>)");
  app.add_option("--dds-config", dds_config, "Cyclone DDS XML config (default: KWSIM_DDS_CONFIG, else loopback)");

  std::string view = "ap", label, image_out;
  int xray_clients = 1;
  auto* shot = app.add_subcommand("xray-shot", "one X-ray image from every X-ray client; waits for the first image");
  shot->add_option("--view", view, "ap | lateral | oblique | LAO/RAO/CRAN/CAUD<deg>,... (default ap)");
  shot->add_option("--label", label, "file name an X-ray client with --save-dir writes the shot under");
  shot->add_option("--xray-clients", xray_clients, "X-ray clients to wait for before sending (default 1; 0: none)")
      ->check(CLI::Range(0, 16));
  shot->add_option("-o,--output", image_out, "save the first image's PNG here");
  double pedal_s = 1.0;
  auto* fluoro = app.add_subcommand("fluoro", "hold the fluoroscopy pedal for some seconds (pressed every 0.5 s), then release");
  fluoro->add_option("--seconds", pedal_s, "how long (default 1)")->check(CLI::Range(0.0, 600.0));
  fluoro->add_option("--view", view, "as for xray-shot");
  fluoro->add_option("--xray-clients", xray_clients, "as for xray-shot")->check(CLI::Range(0, 16));
  std::string trainee;
  auto* start = app.add_subcommand("start", "start the servo of a server run with --wait-for-start");
  start->add_option("--trainee", trainee, "trainee id (at most 64 characters; ServerStatus.trainee_id)");
  auto* reset = app.add_subcommand("reset", "back to Free with a fresh volume (a new attempt)");
  std::string scenario;
  auto* load = app.add_subcommand("load-scenario", "load a scenario file, or 'default'");
  load->add_option("scenario", scenario, "path or 'default'")->required();
  std::string name;
  double value = 0.0;
  auto* set = app.add_subcommand("set", "set a run-time parameter (SI units; README's parameter table)");
  set->add_option("name", name, "parameter")->required();
  set->add_option("value", value, "value, SI")->required();
  int wire_id = 0, instance = 0;
  auto* select = app.add_subcommand("select-wire", "mount a catalogue wire");
  select->add_option("wire_id", wire_id, "catalogue id")->required()->check(CLI::Range(1, 65535));
  auto* align = app.add_subcommand("align-wire", "#6: align with a wire left in the bone");
  align->add_option("--instance", instance, "placed wire instance (default 0: the last discarded)")->check(CLI::Range(0, 65535));
  std::string export_path;
  bool export_density = false, export_raw = false;
  auto* exp = app.add_subcommand("export", "write the drilled volume (NRRD/MetaImage, labels beside it) on the server's machine");
  exp->add_option("path", export_path,
                  "file (.nrrd, .nhdr, .mha, .mhd) or existing directory; relative: against this command's working "
                  "directory; omitted: the server's --export-dir");
  exp->add_flag("--density", export_density, "float density in g/cc instead of HU (short)");
  exp->add_flag("--raw", export_raw, "uncompressed data instead of gzip/zlib");
  CLI11_PARSE(app, argc, argv);

  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
  try {
    dds::Participant p({dds::DomainFromEnv(0), dds_config, "kwsim-command"});
    client::CommandClient cc(p, client_id);
    if (!cc.WaitForServer(timeout)) {
      std::fprintf(stderr, "kwsim-command: no server within %.1f s (domain %u)\n", timeout_s, p.domain_id());
      return 3;
    }
    if (*start) return Report(cc.Send(client::CommandClient::StartSession(trainee), timeout), "start");
    if (*reset) return Report(cc.Send(client::CommandClient::Reset(), timeout), "reset");
    if (*load) return Report(cc.Send(client::CommandClient::LoadScenario(scenario), timeout), "load-scenario");
    if (*set) return Report(cc.Send(client::CommandClient::SetParameter(name, value), timeout), "set");
    if (*select) return Report(cc.Send(client::CommandClient::SelectWire(static_cast<uint16_t>(wire_id)), timeout), "select-wire");
    if (*align) return Report(cc.Send(client::CommandClient::AlignWire(static_cast<uint16_t>(instance)), timeout), "align-wire");
    if (*exp) {
      kwsim_Command c{};
      c.kind = kwsim_COMMAND_EXPORT_VOLUME;
      std::string path = export_path;
      // The server resolves relative paths against its own directory: make
      // this one absolute (the server usually runs on this machine).
      if (!path.empty() && std::filesystem::path(path).is_relative())
        path = (std::filesystem::current_path() / path).lexically_normal().string();
      if (path.size() >= sizeof c.text) {
        std::fprintf(stderr, "kwsim-command: export: path of %zu characters, at most %zu\n", path.size(), sizeof c.text - 1);
        return 2;
      }
      std::snprintf(c.text, sizeof c.text, "%s", path.c_str());
      c.value = (export_density ? 1.0 : 0.0) + (export_raw ? 2.0 : 0.0);
      const client::CommandOutcome out = cc.Send(c, timeout);
      const int status = Report(out, "export");
      if (status == 0) std::printf("kwsim-command: export: %s\n", out.reply->reason.c_str());
      return status;
    }

    // X-ray: the Command is volatile, so wait for the X-ray clients' readers too.
    dds::Reader<kwsim_XrayImage> images(p);
    const auto matched_end = Clock::now() + timeout;
    while (!cc.ServerMatched() || cc.ActingCommandReaders() < 1 + xray_clients || images.MatchedWriters() < xray_clients) {
      if (Clock::now() > matched_end) {
        std::fprintf(stderr, "kwsim-command: %d X-ray client(s) not found within %.1f s\n", xray_clients, timeout_s);
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (*fluoro) {
      // Fluoroscopy frames already latched (transient-local) are not this hold's.
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      images.TakeEach([](const kwsim_XrayImage&, const dds::SampleInfo&) {});
      kwsim_Command c = client::CommandClient::FluoroPedal(true);
      if (!ViewOf(view, &c)) return 2;
      const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(pedal_s));
      int status = 0;
      while (Clock::now() < end && status == 0) {
        status = Report(cc.Send(c, timeout), "fluoro pedal pressed");
        std::this_thread::sleep_for(std::min<Clock::duration>(std::chrono::milliseconds(500), std::max<Clock::duration>(Clock::duration::zero(), end - Clock::now())));
      }
      uint64_t frames = 0;
      images.TakeEach([&](const kwsim_XrayImage& m, const dds::SampleInfo&) { frames += m.mode == kwsim_XRAY_MODE_FLUORO; });
      const int released = Report(cc.Send(client::CommandClient::FluoroPedal(false), timeout), "fluoro pedal released");
      std::printf("kwsim-command: %llu fluoroscopy images received\n", static_cast<unsigned long long>(frames));
      return status ? status : released;
    }
    kwsim_Command c = client::CommandClient::XrayShot(kwsim_XRAY_AP);
    if (!ViewOf(view, &c)) return 2;
    std::snprintf(c.text, sizeof c.text, "%s", label.c_str());
    const client::CommandOutcome out = cc.Send(c, timeout);
    if (const int status = Report(out, "xray-shot"); status != 0) return status;
    if (xray_clients == 0) return 0;
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      bool got = false;
      images.WaitTakeEach([&](const kwsim_XrayImage& m, const dds::SampleInfo&) {
        if (got || m.mode != kwsim_XRAY_MODE_SHOT || m.request_id != out.reply->command_id ||
            cc.client_id() != m.requester_id)
          return;
        got = true;
        std::printf("kwsim-command: image from '%s': %ux%u, %u-bit PNG %u bytes, %u wires, rendered in %.0f ms; "
                    "shots %u, fluoroscopy %.1f s, exposure %.2f s\n",
                    m.source_id, m.width, m.height, m.bits, m.png._length, m.wires, m.render_ms, m.shots_total,
                    m.fluoro_time_s, m.exposure_time_s);
        if (!image_out.empty()) {
          std::ofstream f(image_out, std::ios::binary);
          f.write(reinterpret_cast<const char*>(m.png._buffer), m.png._length);
          if (!f) std::fprintf(stderr, "kwsim-command: -o %s: could not write\n", image_out.c_str());
        }
      }, std::chrono::milliseconds(100));
      if (got) return 0;
    }
    std::fprintf(stderr, "kwsim-command: no image for shot %llu within %.1f s\n",
                 static_cast<unsigned long long>(out.reply->command_id), timeout_s);
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kwsim-command: %s\n", e.what());
    return 3;
  }
}
