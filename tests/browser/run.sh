#!/usr/bin/env bash
# The browser tests: a real Chromium (Debian's chromium) driven by npm playwright-core.
# Usage: run.sh SCRIPT.mjs BUILD_DIR SRC_DIR. Skips (77, loudly) when a tool is missing; CI
# installs them all (.ci/deps), so there they run.
set -u
script=$1 build=$(cd "$2" && pwd) src=$(cd "$3" && pwd)
need() { echo "SKIP (loud): $1 -- bash .ci/deps installs it" >&2; exit 77; }
command -v node >/dev/null || need "node is missing"
[ -x /usr/bin/chromium ] || need "/usr/bin/chromium (Debian's chromium) is missing"
command -v mosquitto >/dev/null && command -v mosquitto_sub >/dev/null && command -v mosquitto_pub >/dev/null ||
  need "mosquitto and mosquitto-clients are missing"
[ -f "$src/node_modules/playwright-core/package.json" ] || need "node_modules/playwright-core is missing (npm ci)"
[ -f "$build/dashboard/index.html" ] || need "$build/dashboard/ was not built (node_modules was missing when CMake ran)"
command -v python3 >/dev/null || need "python3 is missing"
exec node "$src/tests/browser/$script" "$build" "$src"
