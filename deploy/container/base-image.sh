#!/usr/bin/env bash
# Build a Python base image from Debian's own packages, for machines where no image registry is
# reachable (so `FROM python:3.11-slim` cannot be pulled). debootstrap a minimal bookworm with
# python3 + venv, import it into podman as IMAGE. Cached: if IMAGE already exists, do nothing.
#   usage: deploy/container/base-image.sh [IMAGE]   (default localhost/blimp-base:bookworm)
# Needs root, debootstrap and podman (deploy/setup/system-deps.sh installs both).
set -euo pipefail
image="${1:-localhost/blimp-base:bookworm}"
mirror="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"
if podman image exists "$image"; then
  echo "base-image: $image exists (cached), not rebuilding" >&2
  exit 0
fi
root="$(mktemp -d /var/tmp/blimp-base.XXXXXX)"
cleanup() {
  # debootstrap can leave the target's /proc (or /sys) mounted: unmount before removing, and
  # never let rm cross into another file system.
  findmnt -rn -o TARGET | grep -F "$root/" | sort -r | xargs -r -n1 umount -l 2>/dev/null || true
  rm -rf --one-file-system "$root" "$root.log"
}
trap cleanup EXIT
echo "base-image: debootstrap bookworm (minbase + python3, python3-venv) into $root" >&2
start=$(date +%s)
debootstrap --variant=minbase --include=python3,python3-venv bookworm "$root" "$mirror" \
  >"$root.log" 2>&1 || { tail -20 "$root.log" >&2; exit 1; }
findmnt -rn -o TARGET | grep -F "$root/" | sort -r | xargs -r -n1 umount -l 2>/dev/null || true
# Smaller image: no apt lists, docs or caches.
rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/*.bin "$root"/usr/share/doc/* \
  "$root"/usr/share/man/* "$root"/usr/share/locale/*
tar -C "$root" --one-file-system --exclude=./proc/* --exclude=./sys/* -c . | podman import \
  --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
  --change 'CMD ["python3"]' - "$image" >/dev/null
echo "base-image: built $image in $(( $(date +%s) - start )) s" >&2
