#!/usr/bin/env bash
# Build the sign-off report of the reference machine and render it to PNG with headless
# Chromium, to look at it as a reviewer would (clipped labels, unreadable axes).
#
#   tests/render-report.sh [OUT_DIR]        (default: $CARGO_TARGET_DIR/report, else target/report)
#
# Writes OUT_DIR/report.html, OUT_DIR/report.json and OUT_DIR/report.png (1240 px wide, the
# page's full height). Needs chromium (Debian: apt-get install -y chromium). Extra arguments
# after OUT_DIR go to `recovol report` (e.g. --payload 30kg..38kg).
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir="${CARGO_TARGET_DIR:-target}"
out="${1:-$target_dir/report}"
shift || true
mkdir -p "$out"
out="$(cd "$out" && pwd)"

cargo build --release --quiet
# The binary cargo built, wherever CARGO_TARGET_DIR puts it.
bin="$(cargo build --release --message-format=json-render-diagnostics 2>/dev/null \
    | sed -n 's/.*"executable":"\([^"]*recovol\)".*/\1/p' | tail -n 1)"
bin="${bin:-$target_dir/release/recovol}"
start=$(date +%s%N)
"$bin" report configs/alur-1500.toml --out "$out/report.html" \
    --json "$out/report.json" "$@"
end=$(date +%s%N)
echo "report built in $(( (end - start) / 1000000 )) ms"

chrome="$(command -v chromium || command -v chromium-browser || command -v google-chrome || true)"
if [ -z "$chrome" ]; then
    echo "no chromium found: apt-get install -y chromium" >&2
    exit 1
fi
profile="$(mktemp -d)"
trap 'rm -rf "$profile"' EXIT
# Tall enough for the whole page; the screenshot is cropped to the page's height below.
"$chrome" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --hide-scrollbars --screenshot="$out/report.png" \
    --window-size=1240,9000 "file://$out/report.html" 2>/dev/null
# Also the print layout (A4), to check the page breaks.
"$chrome" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --no-pdf-header-footer --print-to-pdf="$out/report.pdf" \
    "file://$out/report.html" 2>/dev/null || true
echo "wrote $out/report.png and $out/report.pdf"
