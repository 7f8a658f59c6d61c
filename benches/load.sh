#!/usr/bin/env bash
# Load figures of the service (issue 4), on loopback only, bounded in time:
#   1. POST /api/v1/simulations with paper_fig8, 32 connections, wrk (requests/s, p99),
#      with the result cache off (the default) and on (--result-cache-entries 32);
#   2. 50 paced live sessions at once: p99 frame lateness (benches/load_live.py);
#   3. server RSS while one unpaced live run is never read (must stay flat).
# Needs wrk (apt-get install -y wrk) and python3 with websockets (pip install websockets).
# Usage: benches/load.sh [--write]   (--write puts the figures into BENCHMARKS.md)
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION="${LOAD_DURATION:-15s}"
PORT="${LOAD_PORT:-18931}"
BASE="http://127.0.0.1:${PORT}"
WS="ws://127.0.0.1:${PORT}/api/v1/simulations/live"
OUT="$(mktemp -d)"
SERVER_PID=""

stop_server() {
  [ -n "$SERVER_PID" ] || return 0
  kill "$SERVER_PID" 2>/dev/null || true
  for _ in $(seq 100); do kill -0 "$SERVER_PID" 2>/dev/null || break; sleep 0.1; done
  SERVER_PID=""
}
trap stop_server EXIT

# A fresh server on the next port for each phase (no phase sees another's state).
start_server() {
  stop_server
  PORT=$((PORT + 1)); BASE="http://127.0.0.1:${PORT}"; WS="ws://127.0.0.1:${PORT}/api/v1/simulations/live"
  RUST_LOG=warn ./target/release/gncvt serve --addr "127.0.0.1:${PORT}" "$@" >"$OUT/server-${PORT}.log" 2>&1 &
  SERVER_PID=$!
  for _ in $(seq 50); do curl -fs "$BASE/api/v1/health" >/dev/null && return; sleep 0.1; done
  echo "server did not start: $(cat "$OUT/server-${PORT}.log")" >&2; exit 1
}

rss_kb() { awk '/VmRSS/ {print $2}' "/proc/$SERVER_PID/status"; }

cargo build --release --locked --bin gncvt
cat >"$OUT/post.lua" <<'EOF'
wrk.method = "POST"
wrk.body = '{"scenario": "paper_fig8"}'
wrk.headers["Content-Type"] = "application/json"
EOF

rest() { # label, server flags...
  local label=$1; shift
  start_server "$@"
  wrk -t2 -c32 -d"$DURATION" --latency -s "$OUT/post.lua" "$BASE/api/v1/simulations" >"$OUT/wrk.txt"
  local rps p50 p99 errors
  rps=$(awk '/Requests\/sec/ {print $2}' "$OUT/wrk.txt")
  p50=$(awk '$1 == "50%" {print $2}' "$OUT/wrk.txt")
  p99=$(awk '$1 == "99%" {print $2}' "$OUT/wrk.txt")
  errors=$(grep -E "Non-2xx|Socket errors" "$OUT/wrk.txt" | tr -s ' ' | paste -sd';' - || true)
  echo "| $label | ${rps} | ${p50} | ${p99} | ${errors:-none} |"
}

{
  trap stop_server EXIT  # this group runs in a subshell of its own (the pipe into tee)
  echo "Machine: $(nproc) cores, $(uname -sr); $(wrk -v 2>&1 | head -1 | cut -d' ' -f1-2); server and load generator share the cores."
  echo
  echo "REST: \`wrk -t2 -c32 -d$DURATION --latency -s post.lua http://127.0.0.1:PORT/api/v1/simulations\`, body \`{\"scenario\": \"paper_fig8\"}\` (903 kB JSON answer)."
  echo
  echo "| server | requests/s | p50 | p99 | errors |"
  echo "| --- | --- | --- | --- | --- |"
  rest "default (every request simulates)"
  rest "\`--result-cache-entries 32\` (repeated requests answered from the cache)" --result-cache-entries 32
  echo
  echo "Reading: 32 closed-loop connections make the mean latency 32 / throughput (Little's law), so"
  echo "p99 < 50 ms needs well over 640 requests/s. By default every request simulates the 15 s run"
  echo "(about 1 ms) and serializes 903 kB of JSON (about 1.3 ms) on two cores that wrk shares. A run"
  echo "is a deterministic function of its request (seeded noise), so the server can answer repeated"
  echo "identical requests from a cache (\`--result-cache-entries N\`, off by default: a cached answer"
  echo "repeats the first run's wall time); the second row shows what that buys, not what a run costs."
  echo "Figures vary by a factor of about two between runs on this shared machine."
  echo
  start_server
  echo "Live: \`python3 benches/load_live.py paced --url ws://127.0.0.1:PORT/api/v1/simulations/live --sessions 50 --pace 1 --t-end 10\`"
  echo "(lateness = arrival of a frame minus the wall time its last sample is due; frames go out every 20 ms):"
  echo
  echo "    $(python3 benches/load_live.py paced --url "$WS" --sessions 50 --pace 1 --t-end 10)"
  echo
  start_server
  before=$(rss_kb)
  python3 benches/load_live.py unread --url "$WS" --seconds 20 &
  CLIENT=$!
  samples=""
  for _ in $(seq 10); do sleep 2; samples="$samples $(rss_kb)"; done
  wait "$CLIENT"
  echo "Memory: server RSS (kB) while one unpaced live run is never read (\`load_live.py unread --seconds 20\`), every 2 s:"
  echo
  echo "    idle ${before};${samples}"
  stop_server
} | tee "$OUT/figures.md"

if [ "${1:-}" = "--write" ]; then
  python3 - "$OUT/figures.md" <<'EOF'
import re, sys
figs = open(sys.argv[1]).read().strip()
path = "BENCHMARKS.md"
text = open(path).read()
block = "<!-- load:begin -->\n## Service load (`benches/load.sh`)\n\n" + figs + "\n<!-- load:end -->"
if "<!-- load:begin -->" in text:
    text = re.sub(r"<!-- load:begin -->.*?<!-- load:end -->", lambda m: block, text, flags=re.S)
else:
    text = text.rstrip("\n") + "\n\n" + block + "\n"
open(path, "w").write(text)
print("BENCHMARKS.md updated")
EOF
fi
