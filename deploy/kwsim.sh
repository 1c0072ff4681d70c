#!/usr/bin/env bash
# kwsim.sh — set up, build, run, test and benchmark the K-wire drilling simulator.
#
#   deploy/kwsim.sh setup   install the missing Debian packages (sudo when not root)
#   deploy/kwsim.sh build   configure and build build/ (Release)
#   deploy/kwsim.sh demo    setup + build + the main job: default scenario, headless
#   deploy/kwsim.sh test    setup + build + ctest, then the ASan+UBSan build's ctest
#   deploy/kwsim.sh bench   setup + build + every benchmark, one JSON line per figure
#   deploy/kwsim.sh fuzz    setup + clang build-fuzz/ + every libFuzzer target for KWSIM_FUZZ_SECONDS
#
# Environment: KWSIM_JOBS (parallel build jobs, default nproc), KWSIM_DDS_CONFIG
# (Cyclone config, default deploy/cyclonedds-loopback.xml), KWSIM_DOMAIN (DDS domain id),
# KWSIM_FUZZ_SECONDS (per fuzz target, default 60), KWSIM_FUZZ_MEMORY_MB (default 512).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="$ROOT/build"
BUILD_ASAN="$ROOT/build-asan"
JOBS="${KWSIM_JOBS:-$(nproc)}"
export KWSIM_DDS_CONFIG="${KWSIM_DDS_CONFIG:-$ROOT/deploy/cyclonedds-loopback.xml}"

# Every Debian package the project builds, tests or runs with.
PACKAGES=(
  build-essential cmake pkg-config git
  cyclonedds-dev cyclonedds-tools
  libbullet-dev libeigen3-dev libopencv-dev libzstd-dev libgdcm-dev libgdcm-tools
  libnifti2-dev libassimp-dev libopencv-contrib-dev python3-nibabel zlib1g-dev
  plastimatch
  libglfw3-dev libimgui-dev libstb-dev fonts-dejavu-core xvfb xauth x11-utils
  nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  iproute2 nftables
  libfastrtps-dev fastddsgen default-jre-headless
)
# Only `fuzz` needs these (clang's libFuzzer and sanitizer runtimes, llvm-symbolizer).
FUZZ_PACKAGES=(clang libclang-rt-14-dev llvm)

log() { printf '[kwsim] %s\n' "$*" >&2; }

cmd_setup() {  # cmd_setup [extra packages...]
  local missing=()
  for p in "${PACKAGES[@]}" "$@"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  log "setup: ${#missing[@]} Debian packages missing"
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { log "need root or sudo to install: ${missing[*]}"; exit 1; }
    sudo="sudo"
  fi
  log "installing (apt-get, a few minutes on a fresh machine): ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# The test suite's Node.js side: the MCAP reference readers (@mcap/core,
# @mcap/nodejs) and Foxglove's OMG IDL decoder read the recorder's files
# (tests/node/package-lock.json pins them; npm's registry is the source).
setup_node() {
  if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
    log "setup: installing Node.js and npm (Debian nodejs, npm)"
    local sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends nodejs npm >/dev/null
  fi
  local dir="$ROOT/tests/node" stamp="$ROOT/tests/node/node_modules/.kwsim-lock"
  if [ -f "$stamp" ] && cmp -s "$dir/package-lock.json" "$stamp"; then return 0; fi
  log "setup: npm ci in tests/node (@mcap/core, @mcap/nodejs, @foxglove/omgidl-parser, @foxglove/omgidl-serialization, fzstd)"
  npm ci --prefix "$dir" --no-audit --no-fund --loglevel=error >&2
  cp "$dir/package-lock.json" "$stamp"
}

configure() {  # configure DIR [cmake args...]
  local dir="$1"; shift
  if [ ! -f "$dir/CMakeCache.txt" ]; then
    cmake -S "$ROOT" -B "$dir" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
  else
    cmake -S "$ROOT" -B "$dir" "$@" >/dev/null
  fi
}

# Builds into DIR with the full log in DIR/build.log, printing the build's
# progress every 10 % (a first build takes minutes on 2 cores); on failure
# prints the errors and the end of the log and stops.
build_dir() {  # build_dir DIR
  local log="$1/build.log"
  log "building $(basename "$1")/ with $JOBS jobs (log: $log)"
  # The build's own exit status, through the pipe that shows its progress.
  { local status=0; cmake --build "$1" -j "$JOBS" 2>&1 || status=$?; echo "$status" >"$1/build.rc"; } | tee "$log" |
    awk '/^\[ *[0-9]+%\]/ { p = substr($0, 2, 4) + 0; if (p >= last + 10) { last = p - p % 10; printf "[kwsim]   %3d %%\n", p > "/dev/stderr"; fflush("/dev/stderr") } }'
  local rc
  rc=$(cat "$1/build.rc")
  if [ "$rc" -ne 0 ]; then
    grep -E "error|Error" -A5 "$log" | head -80 >&2 || true
    tail -20 "$log" >&2
    log "build failed in $1 (full log: $log)"
    exit 1
  fi
}

cmd_build() {
  log "configuring build/ (Release)"
  configure "$BUILD"
  build_dir "$BUILD"
}

# A headless X server for the GL clients when there is no display:
# Xvfb picks a free display number (-displayfd); Mesa renders in software.
start_xvfb() {
  if [ -n "${DISPLAY:-}" ] && xdpyinfo >/dev/null 2>&1; then return 0; fi
  local fifo
  fifo="$(mktemp -u)"
  mkfifo "$fifo"
  Xvfb -displayfd 3 -screen 0 1920x1200x24 -nolisten tcp -noreset 3>"$fifo" >/dev/null 2>&1 &
  XVFB_PID=$!
  local number=""
  read -r -t 15 number <"$fifo" || true
  rm -f "$fifo"
  [ -n "$number" ] || { log "Xvfb did not start"; return 1; }
  export DISPLAY=":$number"
  log "headless X server Xvfb on $DISPLAY (Mesa's software rasteriser)"
}

# Waits until FILE contains TEXT (or the process PID is gone, or SECONDS pass).
wait_for_line() {  # wait_for_line FILE TEXT PID SECONDS
  local waited=0
  until grep -q "$2" "$1" 2>/dev/null || ! kill -0 "$3" 2>/dev/null || [ $waited -ge $(($4 * 2)) ]; do
    sleep 0.5; waited=$((waited + 1))
  done
  grep -q "$2" "$1" 2>/dev/null
}

cmd_demo() {
  cmd_setup
  cmd_build
  mkdir -p "$ROOT/out"
  rm -rf "$ROOT/out/display-transitions"
  rm -f "$ROOT"/out/kwsim-default-*-final*  # the last run's exported volume (its name has the time)
  local bin="$BUILD/bin"
  XVFB_PID=""
  start_xvfb || exit 1
  trap '[ -n "$XVFB_PID" ] && kill "$XVFB_PID" 2>/dev/null' EXIT
  # Every client that exists runs beside the server, headless, leaving its
  # output in out/: kwsim-observe (the instructor's view) as JSON lines.
  log "demo: kwsim-observe watching (out/observe.jsonl)"
  "$bin/kwsim-observe" --json --exit-when-gone --duration 600 >"$ROOT/out/observe.jsonl" &
  local observe=$!
  log "demo: kwsim-xray live, shots saved in out/ as PNG and DICOM"
  "$bin/kwsim-xray" --live --save-dir "$ROOT/out" --exit-when-gone --duration 600 >"$ROOT/out/xray.log" 2>&1 &
  local xray=$!
  # Two 3D displays as in a two-screen lab: the trainee's surgeon view (one
  # screenshot per FSM transition) and the planned axis in red-cyan anaglyph
  # with the skin hidden, both shot once the run is over.
  log "demo: kwsim-display x2 (surgeon view, mono; planned axis, anaglyph), screenshots in out/"
  "$bin/kwsim-display" --headless --camera surgeon --transition-shots "$ROOT/out/display-transitions" \
    --screenshot "$ROOT/out/display-surgeon.png" --screenshot-when finished --stats-json "$ROOT/out/display-stats.json" \
    --exit-when-gone --duration 600 >"$ROOT/out/display.log" 2>&1 &
  local display=$!
  "$bin/kwsim-display" --headless --camera plan-axis --stereo anaglyph --hide skin \
    --screenshot "$ROOT/out/display-anaglyph.png" --screenshot-when finished \
    --exit-when-gone --duration 600 >"$ROOT/out/display-anaglyph.log" 2>&1 &
  local display2=$!
  log "demo: kwsim-gui (touch screen), screenshots in out/, its widget state in out/gui-state.json"
  # (from the repository root: the script's screenshot paths are out/...)
  (cd "$ROOT" && exec "$bin/kwsim-gui" --headless --script deploy/demo-gui.json --state-json out/gui-state.json \
    --screenshot out/gui-final.png --exit-when-gone --duration 600) >"$ROOT/out/gui.log" 2>&1 &
  local gui=$!
  log "demo: kwsim-record (every topic to out/session.mcap) and kwsim-report --live (Assessment on DDS)"
  "$bin/kwsim-record" -o "$ROOT/out/session.mcap" --until-server-finished --stats-json "$ROOT/out/record-stats.json" \
    --trainee demo-trainee --status-interval 20 >"$ROOT/out/record.log" 2>&1 &
  local record=$!
  "$bin/kwsim-report" --live --out "$ROOT/out/report-live" --json "$ROOT/out/assessment-live.json" --duration 600 \
    >"$ROOT/out/report-live.log" 2>&1 &
  local report_live=$!
  wait_for_line "$ROOT/out/record.log" "recording" "$record" 20 || log "demo: kwsim-record did not start"
  # Another DDS stack on the same session: the Fast DDS peer (built when
  # Debian's Fast DDS and fastddsgen are there) decodes what the server
  # publishes; its FsmTransitions and Scenes are kept, its ToolStates counted.
  local fastdds=""
  if [ -x "$bin/kwsim-fastdds-peer" ]; then
    log "demo: kwsim-fastdds-peer (eProsima Fast DDS) subscribed, out/fastdds-peer.jsonl"
    "$bin/kwsim-fastdds-peer" subscribe --xml "$ROOT/interop/fastdds/fastdds-loopback.xml" --duration 600 2>"$ROOT/out/fastdds-peer.log" |
      awk '/"topic":"ToolState"/ { n++; next } { print; fflush() } END { printf "{\"event\":\"toolstates\",\"count\":%d}\n", n }' \
      >"$ROOT/out/fastdds-peer.jsonl" &
    fastdds=$!
  fi
  log "demo: the default scenario (embedded hand phantom, scripted operator) on kwsim-server, real-time clock (100 s), DDS on loopback"
  local status=0
  # --clock realtime: the displays and the GUI see the procedure as a trainee
  # would (on the virtual clock the 100 s run takes 1.5 s, and every
  # transition screenshot would show its end).
  # --wait-for-start: the clients join, the displays mesh the hand and the
  # X-ray client takes its shots of the intact hand before the session is
  # started (kwsim-command start, as the GUI's Start button would);
  # --linger 10: the shots after the drilling, and every client gets the
  # final volume and status.
  "$bin/kwsim-server" --scenario default --device sim --clock realtime --wait-for-start --linger 10 \
    --summary-json "$ROOT/out/summary.json" --export-dir "$ROOT/out" "$@" >"$ROOT/out/server.log" 2>&1 &
  local server=$!
  local cmd=("$bin/kwsim-command" --timeout 30)
  # The hand phantom tracked before the session starts: there is no camera
  # here, so kwsim-tracker renders a video of the phantom's printed markers
  # with the hand where the scenario has it (deploy/demo-camera.yaml,
  # deploy/demo-markers.json) and tracks that; the server takes the pose.
  log "demo: kwsim-tracker: HandPose from a rendered video of the phantom's markers (out/tracker.log)"
  wait_for_line "$ROOT/out/server.log" "serving DDS" "$server" 60 || log "demo: the server is not serving DDS yet"
  if "$bin/kwsim-tracker" render --camera-file "$ROOT/deploy/demo-camera.yaml" --markers "$ROOT/deploy/demo-markers.json" \
    --frames 60 -o "$ROOT/out/tracker-demo.avi" >"$ROOT/out/tracker.log" 2>&1; then
    "$bin/kwsim-tracker" track --camera-file "$ROOT/deploy/demo-camera.yaml" --markers "$ROOT/deploy/demo-markers.json" \
      --video "$ROOT/out/tracker-demo.avi" >>"$ROOT/out/tracker.log" 2>&1 || log "demo: kwsim-tracker failed (out/tracker.log)"
  else
    log "demo: kwsim-tracker render failed (out/tracker.log)"
  fi
  for view in ap lateral; do
    "${cmd[@]}" xray-shot --view "$view" --label "xray-before-$view" >&2 || status=$?
  done
  wait_for_line "$ROOT/out/display.log" "surfaces built" "$display" 120 || log "demo: the surgeon-view display has no surfaces yet"
  wait_for_line "$ROOT/out/display-anaglyph.log" "surfaces built" "$display2" 120 || log "demo: the anaglyph display has no surfaces yet"
  "${cmd[@]}" start --trainee demo-trainee >&2 || status=$?
  # The scripted procedure runs its 100 s; then the server lingers.
  wait_for_line "$ROOT/out/server.log" "run done" "$server" 600 || true
  for view in ap lateral; do
    "${cmd[@]}" xray-shot --view "$view" --label "xray-after-$view" >&2 || status=$?
  done
  "${cmd[@]}" fluoro --seconds 1 >&2 || status=$?
  wait "$server" || status=$?
  sed -e 's/^/  /' "$ROOT/out/server.log" >&2
  # The clients exit when they see the server stop (the displays once their
  # screenshot is written).
  wait "$observe" || true
  wait "$xray" || true
  wait "$display" || { log "demo: kwsim-display (surgeon view) failed: $(tail -n 2 "$ROOT/out/display.log")"; status=1; }
  wait "$display2" || { log "demo: kwsim-display (anaglyph) failed: $(tail -n 2 "$ROOT/out/display-anaglyph.log")"; status=1; }
  wait "$gui" || { log "demo: kwsim-gui failed: $(tail -n 3 "$ROOT/out/gui.log")"; status=1; }
  wait "$record" || { log "demo: kwsim-record failed: $(tail -n 3 "$ROOT/out/record.log")"; status=1; }
  kill -TERM "$report_live" 2>/dev/null || true
  if [ -n "$fastdds" ]; then
    pkill -TERM -f "kwsim-fastdds-peer subscribe --xml $ROOT" 2>/dev/null || true
    wait "$fastdds" 2>/dev/null || true
    log "demo: the Fast DDS peer decoded $(grep -o '"count":[0-9]*' "$ROOT/out/fastdds-peer.jsonl" | tail -1 | cut -d: -f2) ToolStates, $(grep -c '"topic":"FsmTransition"' "$ROOT/out/fastdds-peer.jsonl" || true) transitions and $(grep -c '"topic":"Scene"' "$ROOT/out/fastdds-peer.jsonl" || true) Scenes"
  fi
  wait "$report_live" || { log "demo: kwsim-report --live failed: $(tail -n 3 "$ROOT/out/report-live.log")"; status=1; }
  log "demo: $(grep -m1 'messages in' "$ROOT/out/record.log" | sed 's/^kwsim-record: //')"
  log "demo: kwsim-report on the recording: out/report/report.html, out/report.json"
  "$bin/kwsim-report" "$ROOT/out/session.mcap" --out "$ROOT/out/report" --json "$ROOT/out/report.json" \
    >"$ROOT/out/report.log" 2>&1 || { log "demo: kwsim-report failed: $(tail -n 3 "$ROOT/out/report.log")"; status=1; }
  # The recording replayed at 20x to an observer, as an instructor reviews a session.
  log "demo: kwsim-replay of out/session.mcap at 20x, watched by kwsim-observe (out/replay-observe.jsonl)"
  "$bin/kwsim-observe" --json --exit-when-gone --duration 120 >"$ROOT/out/replay-observe.jsonl" &
  local replay_observe=$!
  "$bin/kwsim-replay" "$ROOT/out/session.mcap" --speed 20 --linger 2 --status-interval 0 >"$ROOT/out/replay.log" 2>&1 ||
    { log "demo: kwsim-replay failed: $(tail -n 3 "$ROOT/out/replay.log")"; status=1; }
  kill -TERM "$replay_observe" 2>/dev/null || true
  wait "$replay_observe" || true
  log "demo: $(tail -n 1 "$ROOT/out/replay.log" | sed 's/^kwsim-replay: //'); the observer saw $(grep -c '"event":"transition"' "$ROOT/out/replay-observe.jsonl" || true) transitions"
  local verified=no
  grep -q '"event":"exit".*"volume_verified":true' "$ROOT/out/observe.jsonl" && verified=yes
  log "demo: kwsim-observe saw $(grep -c '"event":"transition"' "$ROOT/out/observe.jsonl" || true) transitions; its volume equals the server's: ${verified}"
  log "demo: $(tail -n 1 "$ROOT/out/xray.log")"
  log "demo: kwsim-display wrote $(find "$ROOT/out/display-transitions" -name '*.png' 2>/dev/null | wc -l) transition screenshots; $(grep -h "frames, frame mean" "$ROOT/out/display.log" | sed 's/^kwsim-display: //')"
  log "demo: outputs in out/ (summary.json: states visited, transitions #1-#12 with times, peak wrench, depth; observe.jsonl: the observer's events; xray-before-ap/lateral and xray-after-ap/lateral .png and .dcm: the live X-ray client's shots of the intact and the drilled hand; display-surgeon.png, display-anaglyph.png and display-transitions/: the 3D displays; gui-running.png (during the drilling), gui-after.png (with the last X-ray), gui-final.png, gui-state.json: the touch GUI; session.mcap: the recording (Foxglove opens it), record-stats.json; report/report.html and report.json: the session report, assessment-live.json: what kwsim-report --live published; replay-observe.jsonl: the replay as an observer saw it; fastdds-peer.jsonl: what the Fast DDS client decoded; kwsim-default-*-final.nrrd, -labels.nrrd, -labels.txt: the drilled volume for 3D Slicer; tracker.log, tracker-demo.avi: the tracked phantom; server.log, xray.log, display.log, gui.log)"
  return $status
}

cmd_test() {
  cmd_setup
  setup_node
  log "building Release in build/"
  cmd_build
  log "running the suite (Release)"
  ctest --test-dir "$BUILD" --output-on-failure -j 2 --timeout 600
  log "building the AddressSanitizer + UndefinedBehaviorSanitizer variant in build-asan/"
  # -O1 -g1: sanitizers catch the same, compile faster than -O2 -g, and
  # stack traces keep file:line.
  configure "$BUILD_ASAN" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DKWSIM_SANITIZE=ON -DKWSIM_BUILD_BENCH=OFF -DKWSIM_BUILD_INTEROP=OFF
  build_dir "$BUILD_ASAN"
  log "running the suite under ASan + UBSan"
  # deploy/lsan.supp: what Mesa's GL stack keeps until exit (the GL clients' tests).
  # -LE release-only: the tests whose figures are timing-bound (1 kHz remote
  # device streams) or that render many full-size llvmpipe frames (stereo
  # modes, the drilled hole) run in the Release pass only; the same code runs
  # under the sanitizers in the other client and server tests.
  ASAN_OPTIONS="detect_leaks=1:abort_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
    LSAN_OPTIONS="suppressions=$ROOT/deploy/lsan.supp:print_suppressions=0" \
    ctest --test-dir "$BUILD_ASAN" --output-on-failure -j 2 --timeout 900 -LE release-only
}

cmd_bench() {
  cmd_setup
  cmd_build
  local status=0
  for b in "$BUILD"/bin/kwsim-bench-*; do
    [ -x "$b" ] || continue
    log "running $(basename "$b")"
    "$b" || { log "$(basename "$b") failed"; status=1; }
  done
  return $status
}

# libFuzzer targets (fuzz/, issue 12): the scenario parser, the volume loaders,
# command/device-input/hand-pose validation with the CDR decoder, the MCAP
# reader and the client's brick decoding. A separate clang build in
# build-fuzz/ (libFuzzer + ASan + UBSan; only the fuzz targets and the
# libraries they use are built). Each target runs KWSIM_FUZZ_SECONDS from the
# committed seeds (fuzz/corpus/<target>/, never written to) plus what earlier
# runs found (build-fuzz/corpus/<target>/). Memory bound: a fuzzer process
# may use at most KWSIM_FUZZ_MEMORY_MB (512 MB) of resident memory and no
# single allocation may exceed it (-rss_limit_mb, -malloc_limit_mb); one
# input may take at most 10 s. A crash, sanitizer report, leak, timeout or
# out-of-memory leaves the input in out/fuzz/<target>/ and makes the command
# fail; out/fuzz/<target>.log is the fuzzer's output.
BUILD_FUZZ="$ROOT/build-fuzz"
FUZZ_TARGETS=(scenario volume validate mcap chunk)

cmd_fuzz() {
  cmd_setup "${FUZZ_PACKAGES[@]}"
  command -v clang++ >/dev/null || { log "fuzz: clang++ not found (Debian: clang libclang-rt-14-dev llvm)"; exit 1; }
  local secs="${KWSIM_FUZZ_SECONDS:-60}" mem="${KWSIM_FUZZ_MEMORY_MB:-512}"
  local flags="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g"
  log "configuring build-fuzz/ (clang, libFuzzer + ASan + UBSan)"
  configure "$BUILD_FUZZ" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS="$flags" \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1" \
    -DKWSIM_FUZZ=ON -DKWSIM_BUILD_TESTS=OFF -DKWSIM_BUILD_BENCH=OFF
  log "building the fuzz targets in build-fuzz/ with $JOBS jobs (log: $BUILD_FUZZ/build.log)"
  if ! cmake --build "$BUILD_FUZZ" -j "$JOBS" --target kwsim_fuzzers >"$BUILD_FUZZ/build.log" 2>&1; then
    grep -E "error" -A5 "$BUILD_FUZZ/build.log" | head -60 >&2 || true
    tail -20 "$BUILD_FUZZ/build.log" >&2
    log "fuzz: build failed (full log: $BUILD_FUZZ/build.log)"
    exit 1
  fi
  local out="$ROOT/out/fuzz" status=0 t
  mkdir -p "$out"
  for t in "${FUZZ_TARGETS[@]}"; do
    local work="$BUILD_FUZZ/corpus/$t" art="$out/$t" rc=0
    mkdir -p "$work" "$art"
    local before
    before=$(find "$art" -type f | wc -l)
    log "fuzz: $t for ${secs} s (at most ${mem} MB)"
    # Leaks count as failures too (LeakSanitizer runs after each input that allocated more than it freed);
    # a 64 MB quarantine (default 256) keeps ASan's own hold well inside the bound on long runs.
    ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:symbolize=1:quarantine_size_mb=64" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
      "$BUILD_FUZZ/bin/kwsim-fuzz-$t" -max_total_time="$secs" -rss_limit_mb="$mem" -malloc_limit_mb="$mem" \
      -timeout=10 -print_final_stats=1 -artifact_prefix="$art/" "$work" "$ROOT/fuzz/corpus/$t" \
      >"$out/$t.log" 2>&1 || rc=$?
    local done_line runs speed
    done_line=$(grep -E '^#[0-9]+[[:space:]]+DONE' "$out/$t.log" | tail -1 || true)
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$out/$t.log" | tail -1)
    speed=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$out/$t.log" | tail -1)
    local found=$(( $(find "$art" -type f | wc -l) - before ))
    if [ "$rc" -ne 0 ] || [ "$found" -gt 0 ]; then
      status=1
      grep -E "ERROR: |SUMMARY: |invariant failed|runtime error|out-of-memory|Test unit written" "$out/$t.log" | head -10 >&2 || true
      log "fuzz: $t FAILED (exit $rc, $found new input(s) in out/fuzz/$t/, log: out/fuzz/$t.log)"
    else
      log "fuzz: $t ok: ${runs:-?} inputs, ${speed:-?} exec/s, $(echo "$done_line" | grep -oE 'cov: [0-9]+ ft: [0-9]+ corp: [0-9]+' || echo 'cov: ?'); no crash, no sanitizer report, within ${mem} MB"
    fi
  done
  return $status
}

case "${1:-}" in
  setup) cmd_setup ;;
  build) cmd_setup; cmd_build ;;
  demo) shift; cmd_demo "$@" ;;
  test) cmd_test ;;
  bench) cmd_bench ;;
  fuzz) cmd_fuzz ;;
  *) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
