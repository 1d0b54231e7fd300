#!/usr/bin/env bash
# Build the wheelhouse for installs with no package index: the image's offline option
# (`--build-arg WHEELHOUSE=1`, or BLIMP_WHEELHOUSE=1 for docker compose) and
# `deploy/sbc/install.sh --wheelhouse`. Run it on a machine that reaches the index:
#   build/wheelhouse/deps/      every dependency of the extras, and the build backend the image
#                               builds the project with (stable: the image layer that installs
#                               them is reused while they do not change)
#   build/wheelhouse/project/   the project's own wheel (changes with every source edit)
#   usage: deploy/container/wheelhouse.sh [EXTRAS] [OUT]   (default vehicle,ground build/wheelhouse)
# EXTRAS=vehicle makes an SBC-sized image (no rerun, pygame, matplotlib, datafusion).
# The wheels must suit the image's Python: CPython 3.11 for both bases (python:3.11-slim and
# Debian bookworm's python3), same architecture as the host.
set -euo pipefail
extras="${1:-vehicle,ground}"
out="${2:-build/wheelhouse}"
python="${PYTHON:-python3}"
cd "$(dirname "$0")/../.."
tmp="$out.tmp"
rm -rf "$tmp" && mkdir -p "$tmp/deps" "$tmp/project"
"$python" -m pip wheel -q --wheel-dir "$tmp/deps" ".[$extras]" "setuptools>=77" 2>&1 \
  | { grep -v -e "^WARNING: Location .* is ignored" -e "BuildBackendWarning" -e "^ *!!" \
      -e "^ *\*\*\*" -e "^ *$" -e "license" -e "corresp(dist" -e "By 2027" -e "See https" \
      -e "or your builds" -e "^ *Please use" >&2 || true; }
mv "$tmp"/deps/blimp_assist-*.whl "$tmp/project/"
printf '%s\n' "$extras" >"$tmp/project/EXTRAS"
# Keep unchanged dependency wheels byte for byte (and their mtimes) so the image layer that
# installs them is reused; replace the set when it differs.
if [ -d "$out/deps" ] && diff -q <(cd "$out/deps" && sha256sum -- *.whl) \
     <(cd "$tmp/deps" && sha256sum -- *.whl) >/dev/null 2>&1; then
  rm -rf "$tmp/deps" && mv "$out/deps" "$tmp/deps"
fi
rm -rf "$out" && mv "$tmp" "$out"
echo "wheelhouse: $(ls "$out/deps" | wc -l) dependency wheels ($(du -sh "$out/deps" | cut -f1))" \
  "+ $(ls "$out"/project/*.whl | xargs -n1 basename) in $out (extras $extras)" >&2
