#!/usr/bin/env bash
# Checks the HTML report in a real browser: installs Debian's chromium when it is
# missing (needs root or sudo and Debian's package archive), then runs the ignored test
# `tests/it/html_browser.rs`, which writes the demo's HTML report, loads it in headless
# Chromium, and checks the rendered DOM and a screenshot (kept in target/html-check/).
set -euo pipefail
cd "$(dirname "$0")/.."
CHROMIUM="${CHROMIUM:-$(command -v chromium || true)}"
if [ -z "$CHROMIUM" ]; then
    echo "html-check: installing Debian's chromium" >&2
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
    CHROMIUM=/usr/bin/chromium
fi
export CHROMIUM
mkdir -p target/html-check
export GRASPBENCH_HTML_CHECK_OUT="$PWD/target/html-check"
cargo test --test it html_browser -- --ignored --nocapture
echo "html-check: screenshot in target/html-check/report.png"
