#!/usr/bin/env bash
# Make a private CA and the certificates and passwords of a secured blimp network (openssl).
#
#   deploy/certs/make-certs.sh [OUT_DIR] [ROUTER_HOST ...]
#
# OUT_DIR (default: deploy/certs) receives:
#   ca.crt, ca.key                the CA (keep ca.key offline: it signs every identity)
#   router.crt, router.key        the router's server certificate (CN=router; subjectAltName:
#                                 localhost, 127.0.0.1 and each ROUTER_HOST given)
#   vehicle.*, ground.*, telemetry.*
#                                 client certificates for mutual TLS; the common name is the
#                                 role the router's access control knows (deploy/zenoh/*acl*)
#   users.txt                     the router's user/password dictionary (user:password lines),
#                                 one random password per role
# Existing files are never overwritten (delete them to re-issue). Private keys are mode 600.
set -euo pipefail

out=${1:-deploy/certs}
shift || true
hosts=("$@")
days=825
roles=(vehicle ground telemetry)

command -v openssl >/dev/null || { echo "error: openssl is not installed" >&2; exit 2; }
mkdir -p "$out"
umask 077

if [[ ! -f "$out/ca.key" ]]; then
  openssl req -x509 -newkey rsa:2048 -nodes -sha256 -days "$days" \
    -keyout "$out/ca.key" -out "$out/ca.crt" -subj "/CN=blimp-ca" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    2>/dev/null
fi

issue() {  # issue NAME EXTENSIONS
  local name=$1 ext=$2
  [[ -f "$out/$name.crt" ]] && return 0
  openssl req -newkey rsa:2048 -nodes -sha256 -keyout "$out/$name.key" -out "$out/$name.csr" \
    -subj "/CN=$name" 2>/dev/null
  printf '%s\n' "$ext" > "$out/$name.ext"
  openssl x509 -req -in "$out/$name.csr" -CA "$out/ca.crt" -CAkey "$out/ca.key" \
    -CAcreateserial -days "$days" -sha256 -extfile "$out/$name.ext" -out "$out/$name.crt" \
    2>/dev/null
  rm -f "$out/$name.csr" "$out/$name.ext"
}

san="DNS:localhost,IP:127.0.0.1"
for h in "${hosts[@]}"; do
  if [[ $h =~ ^[0-9.]+$ ]]; then san+=",IP:$h"; else san+=",DNS:$h"; fi
done
issue router "basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature,keyEncipherment
extendedKeyUsage=serverAuth
subjectAltName=$san"
for role in "${roles[@]}"; do
  issue "$role" "basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature,keyEncipherment
extendedKeyUsage=clientAuth
subjectAltName=DNS:$role"
done

if [[ ! -f "$out/users.txt" ]]; then
  for role in "${roles[@]}"; do
    echo "$role:$(openssl rand -hex 16)"
  done > "$out/users.txt"
fi
chmod 600 "$out"/*.key "$out/users.txt"
chmod 644 "$out"/*.crt
rm -f "$out/ca.srl"
echo "certificates and users.txt in $out (CA: $out/ca.crt)"
