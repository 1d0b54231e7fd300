#!/usr/bin/env bash
# Debian packages the test suite needs: a software Vulkan renderer for headless Rerun screenshots,
# docker-compose (1.29) to validate docker-compose.yml offline, Chromium for the web-viewer test,
# and for the compose test that really runs the containers: podman and podman-compose (no
# Docker engine), runc (crun refuses hybrid cgroup hosts), the CNI dnsname plugin (service names
# on the compose network) and debootstrap (a Python base image from Debian's packages where no
# image registry is reachable); iproute2 for the radio-link test (network namespaces) and
# systemd for `systemd-analyze verify` of the units. Installs only what is missing; needs root
# (or sudo).
set -euo pipefail
want=(mesa-vulkan-drivers chromium docker-compose podman podman-compose runc
      golang-github-containernetworking-plugin-dnsname debootstrap iproute2 systemd)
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
