#!/usr/bin/env bash
# Install Debian's Chromium for the viewer's browser tests (tests/service/app/test_viewer_browser.py), when missing.
# Needs root and apt-get; elsewhere it says why and exits 0, and the browser tests skip with that reason.
set -uo pipefail
if [ -x /usr/bin/chromium ] || command -v chromium >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" != "0" ] || ! command -v apt-get >/dev/null 2>&1; then
  echo "install_chromium: not root or no apt-get; the viewer's browser tests will skip (install chromium to run them)" >&2
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium >/dev/null; }; then
  echo "install_chromium: apt-get could not install chromium; the viewer's browser tests will skip" >&2
fi
exit 0
