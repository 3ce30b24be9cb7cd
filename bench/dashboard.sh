#!/usr/bin/env bash
# bench/dashboard.sh: the live dashboard in Debian's Chromium at 10 snapshots/s for HOURS hours
# of data (default 4): Chromium's CPU (% of one core, in real-time windows of SECONDS s, default
# 60) and memory (PSS of its processes, the page's JS heap) at the start and after each hour.
# Targets (issue 11): under 150 MB and 20 % of one core. Prints figures; never fails on them.
# Needs what the browser tests need (bash .ci/deps). Usage: bench/dashboard.sh [BUILD [HOURS [SECONDS]]]
set -euo pipefail
cd "$(dirname "$0")/.."
build=$(cd "${1:-build}" && pwd)
[ -f "$build/dashboard/index.html" ] && [ -x /usr/bin/chromium ] && [ -d node_modules/playwright-core ] ||
  { echo "bench/dashboard.sh: needs a built dashboard, /usr/bin/chromium and node_modules (bash .ci/deps)" >&2; exit 1; }
exec node bench/dashboard.mjs "$build" "$PWD" "${2:-4}" "${3:-60}"
