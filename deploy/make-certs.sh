#!/bin/sh
# Makes the TLS material of a deployment: a certificate authority of its own and the
# router's certificate, signed by it, for the names the clients connect to.
#
#   deploy/make-certs.sh OUT-DIR NAME [NAME ...]
#
# NAME: each host name or IP address a client puts in `--zenoh-connect tls/NAME:7447`
# (the clients check the router's certificate against it). Writes OUT-DIR/ca.pem (give
# it to every host), OUT-DIR/router.pem and OUT-DIR/router-key.pem (the router's only),
# and OUT-DIR/ca-key.pem (keep it offline: it signs new router certificates). Keys are
# ECDSA P-256; the CA is valid 10 years, the router's certificate 825 days (DAYS=N to
# change it). Needs openssl.
set -eu
if [ $# -lt 2 ]; then
    echo "usage: $0 OUT-DIR NAME [NAME ...]  (NAME: the router's host name or IP)" >&2
    exit 2
fi
out=$1
shift
days=${DAYS:-825}
mkdir -p "$out"
san=""
for n in "$@"; do
    case "$n" in
        *[!0-9.:]*) entry="DNS:$n" ;;  # a name
        *) entry="IP:$n" ;;            # an IPv4 or IPv6 address
    esac
    san="${san:+$san,}$entry"
done
umask 077
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
    -days "${CA_DAYS:-3650}" -subj "/CN=erosion deployment CA" \
    -addext "basicConstraints=critical,CA:TRUE" \
    -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -keyout "$out/ca-key.pem" -out "$out/ca.pem" 2>/dev/null
openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
    -subj "/CN=$1" -keyout "$out/router-key.pem" -out "$out/router.csr" 2>/dev/null
ext="$out/router.ext"
printf 'subjectAltName=%s\nbasicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth\n' \
    "$san" > "$ext"
openssl x509 -req -in "$out/router.csr" -CA "$out/ca.pem" -CAkey "$out/ca-key.pem" \
    -CAcreateserial -days "$days" -extfile "$ext" -out "$out/router.pem" 2>/dev/null
rm -f "$out/router.csr" "$ext" "$out/ca.srl"
chmod 644 "$out/ca.pem" "$out/router.pem"
echo "wrote $out/ca.pem, $out/router.pem, $out/router-key.pem, $out/ca-key.pem for $san"
