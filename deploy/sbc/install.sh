#!/usr/bin/env bash
# Install blimp-assist as system services: on the blimp's SBC (default) or on the ground station.
#
#   sudo deploy/sbc/install.sh --role ground --ground-address 192.168.4.1
#   sudo deploy/sbc/install.sh --ground-address 192.168.4.1 --credentials DIR [--radio-interface wlan0]
#
# Options:
#   --role vehicle|ground   vehicle: onboard router, driver (hardware), controller; pip extra
#                           [vehicle]. ground: router, telemetry, pilot; pip extra [ground].
#   --ground-address ADDR   the ground station's router address (default 192.168.4.1): where the
#                           vehicle connects; on the ground, also a name in the router's certificate
#   --credentials DIR       vehicle: the folder the ground install made (/etc/blimp/vehicle-
#                           credentials on the ground station; copy it over, e.g. scp -r): the CA's
#                           certificate, the vehicle's certificate and key, and the ground,
#                           controller and driver keys that sign and check commands
#   --insecure-link         plain TCP on the radio link, no certificates (every service warns at
#                           start); commands are still signed when keys are installed
#   --radio-interface IF    the SBC's interface of the radio link (vehicle; default wlan0): the
#                           onboard router keeps the IMU and motor commands off it
#   --vehicle-id ID         keys are blimp/ID/... (default blimp1)
#   --wheelhouse DIR        install offline from DIR (deploy/container/wheelhouse.sh makes one)
#   --root DIR              stage everything under DIR instead of / (tests, images): no user is
#                           created and nothing is started; units are enabled with --root
#   --no-enable             install, but do not enable the units
#   --no-realtime           vehicle: the units at default scheduling (a drop-in; see step 4b)
#
# What it does: a `blimp` system user (groups i2c on the vehicle, input on the ground), a venv in
# /opt/blimp/venv with the project and the role's extra, the config in /etc/blimp/ (existing
# files are kept, never overwritten), the units in /etc/systemd/system/, enabled under
# blimp-vehicle.target or blimp-ground.target. Start with `systemctl start blimp-vehicle.target`.
set -euo pipefail

role=vehicle ground_address=192.168.4.1 radio_if=wlan0 vehicle_id=blimp1
wheelhouse="" root="" enable=1 credentials="" insecure=0 realtime=1
die() { echo "error: $*" >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --role) role="${2:?}"; shift 2 ;;
    --ground-address) ground_address="${2:?}"; shift 2 ;;
    --radio-interface) radio_if="${2:?}"; shift 2 ;;
    --vehicle-id) vehicle_id="${2:?}"; shift 2 ;;
    --wheelhouse) wheelhouse="${2:?}"; shift 2 ;;
    --credentials) credentials="${2:?}"; shift 2 ;;
    --insecure-link) insecure=1; shift ;;
    --root) root="${2:?}"; shift 2 ;;
    --no-enable) enable=0; shift ;;
    --no-realtime) realtime=0; shift ;;
    -h|--help) sed -n '2,30p' "$0"; exit 0 ;;
    *) die "unknown option $1 (see --help)" ;;
  esac
done
case "$role" in vehicle|ground) ;; *) die "--role $role: use vehicle or ground" ;; esac
[[ "$vehicle_id" =~ ^[a-z0-9][a-z0-9_-]{0,31}$ ]] || die "--vehicle-id $vehicle_id: use 1-32 of a-z, 0-9, '_' and '-'"
[[ "$ground_address" =~ ^[A-Za-z0-9.:_-]+$ ]] || die "--ground-address $ground_address: not a host name or address"
[[ "$radio_if" =~ ^[A-Za-z0-9._-]{1,15}$ ]] || die "--radio-interface $radio_if: not an interface name"
[ -z "$wheelhouse" ] || [ -d "$wheelhouse" ] || die "--wheelhouse $wheelhouse: no such folder"
if [ "$role" = vehicle ] && [ "$insecure" -eq 0 ]; then
  [ -n "$credentials" ] || die "the vehicle needs --credentials DIR (made by the ground install: /etc/blimp/vehicle-credentials), or --insecure-link"
fi
if [ -n "$credentials" ]; then
  [ "$role" = vehicle ] || die "--credentials is for the vehicle (the ground install makes them)"
  for f in ca.crt vehicle.crt vehicle.key keys/ground.key keys/controller.key keys/driver.key; do
    [ -f "$credentials/$f" ] || die "--credentials $credentials: no $f (use the folder the ground install made)"
  done
fi
[ -n "$root" ] || [ "$(id -u)" -eq 0 ] || die "run as root (sudo), or stage with --root DIR"
repo="$(cd "$(dirname "$0")/../.." && pwd)"
python="${PYTHON:-python3}"
"$python" -c 'import sys, venv; sys.exit(sys.version_info < (3, 11))' 2>/dev/null \
  || die "$python must be Python >= 3.11 with its venv module (apt-get install python3-venv)"

R="${root%/}"
say() { echo "install: $*"; }

# 1. the service user
if [ -z "$R" ]; then
  groups=()
  if [ "$role" = vehicle ]; then getent group i2c >/dev/null || groupadd --system i2c; groups+=(i2c); fi
  if [ "$role" = ground ]; then getent group input >/dev/null || groupadd --system input; groups+=(input); fi
  if ! getent passwd blimp >/dev/null; then
    useradd --system --user-group --home-dir /var/lib/blimp --create-home \
      --shell /usr/sbin/nologin blimp
    say "user blimp created"
  fi
  [ ${#groups[@]} -eq 0 ] || usermod -a -G "$(IFS=,; echo "${groups[*]}")" blimp
else
  say "--root: not creating the blimp user (a real install does: useradd --system blimp)"
fi

# 2. the venv, with only what this machine needs
extra="$role"
install -d "$R/opt/blimp"
"$python" -m venv "$R/opt/blimp/venv"
pip=("$R/opt/blimp/venv/bin/python" -m pip install -q)
if [ -n "$wheelhouse" ]; then
  pip+=(--no-index --find-links "$wheelhouse")
  for sub in deps project; do [ -d "$wheelhouse/$sub" ] && pip+=(--find-links "$wheelhouse/$sub"); done
  pip+=("blimp-assist[$extra]")
else
  pip+=("$repo[$extra]")
fi
"${pip[@]}" 2>&1 | { grep -v -e "^WARNING: Location .* is ignored" -e "BuildBackendWarning" \
  -e "^ *!!" -e "^ *\*\*\*" -e "^ *$" -e "license" -e "corresp(dist" -e "By 2027" \
  -e "See https" -e "or your builds" -e "^ *Please use" >&2 || true; }
"$R/opt/blimp/venv/bin/python" -m pip check -q >/dev/null
cp -r "$repo/deploy" "$R/opt/blimp/" && cp "$repo/README.md" "$R/opt/blimp/README.md"
say "venv $R/opt/blimp/venv with blimp-assist[$extra] ($(du -sh "$R/opt/blimp/venv" | cut -f1))"

# 3. configuration in /etc/blimp (kept if present: it is the operator's)
etc="$R/etc/blimp"
install -d "$etc"
put() {  # put SRC DEST [sed-expression]: install a config file unless DEST exists
  if [ -e "$etc/$2" ]; then say "kept $etc/$2"; return; fi
  if [ $# -ge 3 ]; then sed -e "$3" "$1" >"$etc/$2"; else cp "$1" "$etc/$2"; fi
  chmod 644 "$etc/$2"; say "wrote $etc/$2"
}
owned() {  # owned PATH...: the service user's (a real install), private
  [ -n "$R" ] || chown -R blimp:blimp "$@"
}
certs_paths='s|"deploy/certs/|"/etc/blimp/certs/|g'
keys_line="" link_line=""
if [ "$role" = ground ] && [ "$insecure" -eq 0 ]; then
  # The deployment's CA, the router's and each role's certificates (the CA key stays here, on the
  # ground machine), and the role keys that sign commands.
  bash "$repo/deploy/certs/make-certs.sh" "$etc/certs" "$ground_address" >/dev/null
  "$R/opt/blimp/venv/bin/blimp" keys init "$etc/keys" >/dev/null
  # What the vehicle needs, and only that: moved out of the ground's folders into one bundle.
  bundle="$etc/vehicle-credentials"
  if [ ! -d "$bundle" ]; then
    install -d -m 700 "$bundle" "$bundle/keys"
    cp "$etc/certs/ca.crt" "$etc/certs/vehicle.crt" "$bundle/"
    mv "$etc/certs/vehicle.key" "$bundle/"
    cp "$etc/keys/ground.key" "$bundle/keys/"
    mv "$etc/keys/controller.key" "$etc/keys/driver.key" "$bundle/keys/"
    chmod 600 "$bundle/vehicle.key" "$bundle"/keys/*.key
    say "wrote $bundle: copy it to the SBC (scp -r) and install there with --credentials"
  fi
  owned "$etc/certs" "$etc/keys"
  [ -n "$R" ] || chown root:root "$etc/certs/ca.key"  # signs identities: root's, not a service's
  keys_line="BLIMP_KEYS=/etc/blimp/keys"
elif [ "$role" = vehicle ] && [ -n "$credentials" ]; then
  install -d -m 700 "$etc/certs" "$etc/keys"
  for f in ca.crt vehicle.crt vehicle.key; do [ -e "$etc/certs/$f" ] || cp "$credentials/$f" "$etc/certs/"; done
  for k in ground controller driver; do [ -e "$etc/keys/$k.key" ] || cp "$credentials/keys/$k.key" "$etc/keys/"; done
  chmod 600 "$etc/certs/vehicle.key" "$etc"/keys/*.key
  owned "$etc/certs" "$etc/keys"
  keys_line="BLIMP_KEYS=/etc/blimp/keys"
  say "credentials in $etc/certs and $etc/keys (the vehicle's own certificate and key only)"
fi
[ "$insecure" -eq 0 ] || link_line="BLIMP_INSECURE_LINK=1"
put /dev/stdin blimp.env <<EOF
# Read by the blimp units (EnvironmentFile=).
BLIMP_VEHICLE_ID=$vehicle_id
$keys_line
$link_line
EOF
if [ "$role" = vehicle ]; then
  if [ "$insecure" -eq 1 ]; then
    put "$repo/deploy/zenoh/vehicle-router-insecure.json5" vehicle-router.json5 \
      "s|tcp/192.168.4.1:7447|tcp/$ground_address:7447|; s|\"wlan0\"|\"$radio_if\"|"
  else
    put "$repo/deploy/zenoh/vehicle-router.json5" vehicle-router.json5 \
      "s|tls/192.168.4.1:7447|tls/$ground_address:7447|; s|\"wlan0\"|\"$radio_if\"|; $certs_paths"
  fi
  put "$repo/deploy/zenoh/vehicle-onboard.json5" vehicle-onboard.json5
  put <(cat "$repo/deploy/vehicles/gt-mab.toml"; echo; cat "$repo/deploy/vehicles/gt-mab-hardware.toml") vehicle.toml
  units=(blimp-router-onboard.service blimp-driver.service blimp-controller.service)
  target=blimp-vehicle.target
else
  if [ "$insecure" -eq 1 ]; then
    put "$repo/deploy/zenoh/router.json5" router.json5
    put "$repo/deploy/zenoh/ground-client.json5" ground-client.json5
    put "$repo/deploy/zenoh/ground-client.json5" telemetry-client.json5
  else  # mutual TLS and the per-role access control; the tools are the router's TLS clients
    put "$repo/deploy/zenoh/router-mtls.json5" router.json5 "$certs_paths"
    put "$repo/deploy/zenoh/client-mtls-ground.json5" ground-client.json5 \
      "s|tls/192.168.4.1:7447|tls/127.0.0.1:7447|; $certs_paths"
    put "$repo/deploy/zenoh/client-mtls-telemetry.json5" telemetry-client.json5 \
      "s|tls/192.168.4.1:7447|tls/127.0.0.1:7447|; $certs_paths"
  fi
  units=(blimp-router-ground.service blimp-telemetry.service blimp-pilot.service)
  target=blimp-ground.target
fi

# 4. the units
install -d "$R/etc/systemd/system"
for unit in "${units[@]}" "$target"; do
  install -m 644 "$repo/deploy/systemd/$unit" "$R/etc/systemd/system/$unit"
done
say "units ${units[*]} $target in $R/etc/systemd/system"

# 4b. real time. The vehicle units run SCHED_FIFO with their memory locked (`blimp bench rt`
# measured what that buys beside busy processes: see the README). systemd refuses to start a unit
# whose scheduler the kernel refuses (e.g. RT group scheduling with no runtime for services), so
# where SCHED_FIFO is not allowed, or with --no-realtime, a drop-in puts the units back to the
# default scheduler: the vehicle still flies, with default scheduling's jitter.
if [ "$role" = vehicle ]; then
  if [ "$realtime" -eq 1 ] && [ -z "$R" ] && ! chrt -f 1 true 2>/dev/null; then
    realtime=0; say "real time: this kernel refuses SCHED_FIFO here"
  fi
  for unit in "${units[@]}"; do
    dropin="$R/etc/systemd/system/$unit.d/default-scheduling.conf"
    if [ "$realtime" -eq 1 ]; then rm -f "$dropin"; continue; fi
    install -d "$(dirname "$dropin")"
    printf '%s\n' "# Written by install.sh: default scheduling (no SCHED_FIFO) for this unit." \
      "[Service]" "CPUSchedulingPolicy=other" "CPUSchedulingPriority=0" >"$dropin"
  done
  if [ "$realtime" -eq 1 ]; then say "real time: SCHED_FIFO units"
  else say "real time: units at default scheduling (drop-ins UNIT.d/default-scheduling.conf)"; fi
fi

# 5. enable (start is the operator's call: `systemctl start $target`)
if [ "$enable" -eq 1 ]; then
  if [ -n "$R" ]; then
    systemctl --root="$R" enable "$target" "${units[@]}" >/dev/null 2>&1
  else
    systemctl daemon-reload
    systemctl enable "$target" "${units[@]}"
  fi
  say "enabled $target (${units[*]})"
fi
say "done. Check: systemctl start $target && systemctl status '${units[0]%.service}*'" \
  "&& journalctl -u ${units[1]} -f"
[ "$role" = vehicle ] && say "before the first flight: /opt/blimp/venv/bin/blimp driver --backend hardware --dry-run --vehicle-file /etc/blimp/vehicle.toml"
exit 0
