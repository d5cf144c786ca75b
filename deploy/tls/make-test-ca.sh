#!/usr/bin/env bash
# Makes a throw-away test CA and a router certificate for SAMe's TLS deployment and tests.
#
#   deploy/tls/make-test-ca.sh [OUT_DIR]     (default: deploy/tls/out, git-ignored)
#
# Writes ca.pem/ca.key (the CA), router.pem/router.key (CN and SAN: localhost, 127.0.0.1).
# For production, use your organisation's CA instead; never commit private keys.
set -euo pipefail
out="${1:-$(dirname "$0")/out}"
mkdir -p "$out"
cd "$out"
days=30
openssl req -x509 -newkey rsa:2048 -nodes -days "$days" -sha256 \
  -keyout ca.key -out ca.pem -subj "/CN=SAMe test CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  2>/dev/null
openssl req -newkey rsa:2048 -nodes -keyout router.key -out router.csr \
  -subj "/CN=localhost" 2>/dev/null
cat > router.ext <<'EXT'
basicConstraints=CA:FALSE
keyUsage=critical,digitalSignature,keyEncipherment
extendedKeyUsage=serverAuth,clientAuth
subjectAltName=DNS:localhost,IP:127.0.0.1
EXT
openssl x509 -req -in router.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days "$days" \
  -sha256 -extfile router.ext -out router.pem 2>/dev/null
rm -f router.csr router.ext ca.srl
chmod 600 ca.key router.key
echo "test CA and router certificate written to $out"
