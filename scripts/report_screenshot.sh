#!/usr/bin/env bash
# Renders a run's report.html in headless Chromium and saves a screenshot beside it.
# Usage: scripts/report_screenshot.sh RUN_DIR [WIDTHxHEIGHT]   (Debian: apt-get install chromium)
set -euo pipefail
dir=${1:?usage: scripts/report_screenshot.sh RUN_DIR [WIDTHxHEIGHT]}
size=${2:-1280x4000}
report="$(cd "$dir" && pwd)/report.html"
[ -f "$report" ] || { echo "no $report: run \`cuetwin report $dir\` first" >&2; exit 1; }
browser=$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)
[ -n "$browser" ] || { echo "no Chromium: apt-get install -y chromium" >&2; exit 1; }
out="$(dirname "$report")/report.png"
"$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --window-size="${size/x/,}" --screenshot="$out" "file://$report" 2>/dev/null
echo "$out"
