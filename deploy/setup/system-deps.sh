#!/usr/bin/env bash
# Debian packages the test suite needs: a software Vulkan renderer for headless Rerun screenshots,
# docker-compose (1.29) to validate docker-compose.yml offline (no Docker engine is needed),
# and Chromium for the web-viewer test. Installs only what is missing; needs root (or sudo).
set -euo pipefail
want=(mesa-vulkan-drivers chromium docker-compose)
missing=()
for pkg in "${want[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null; then
  echo "system-deps: no apt-get; install ${missing[*]} by hand (the tests that need them skip)" >&2
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "system-deps: installing ${missing[*]}" >&2
$SUDO apt-get update -q >/dev/null
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
