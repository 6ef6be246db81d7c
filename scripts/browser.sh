#!/usr/bin/env bash
# The headless browser the viewer test drives: Debian's chromium package, installed here when
# missing and the machine lets us (root, apt). Never a downloaded browser build.
set -uo pipefail
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "scripts/browser.sh: installing Debian's chromium for the viewer test"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium) \
    >/tmp/h4d-chromium-install.log 2>&1 || echo "scripts/browser.sh: chromium install failed (see /tmp/h4d-chromium-install.log)"
else
  echo "scripts/browser.sh: no chromium and no way to install it here; the viewer test will skip (fail under CI)"
fi
exit 0
