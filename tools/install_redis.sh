#!/usr/bin/env bash
# Install Debian's redis-server for the shared workspace store's tests (tests/service/app/test_shared_store.py),
# when missing; the tests start their own on a free port. Needs root and apt-get; elsewhere it says why and exits
# 0, and those tests skip with that reason.
set -uo pipefail
if command -v redis-server >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" != "0" ] || ! command -v apt-get >/dev/null 2>&1; then
  echo "install_redis: not root or no apt-get; the shared store's tests will skip (install redis-server to run them)" >&2
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends redis-server >/dev/null; }; then
  echo "install_redis: apt-get could not install redis-server; the shared store's tests will skip" >&2
fi
exit 0
