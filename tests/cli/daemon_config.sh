#!/bin/sh
# keystoned --check-config: the shipped files pass, broken ones fail with
# FILE:LINE: KEY in the message.
set -u
bin=$1
src=$(cd "$(dirname "$0")/../.." && pwd)
[ -x "$bin/keystoned" ] || { echo "SKIP: keystoned not built"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

for f in "$src/config/sim.conf" "$src/config/keystoned.conf"; do
    "$bin/keystoned" --check-config "$f" >/dev/null || fail "$f does not validate"
done

expect() {  # expect TEXT PATTERN
    printf '%b' "$1" >"$tmp/bad.conf"
    if "$bin/keystoned" --check-config "$tmp/bad.conf" 2>"$tmp/err"; then fail "accepted: $1"; fi
    grep -qF "$2" "$tmp/err" || fail "message lacks '$2': $(cat "$tmp/err")"
}
expect '[camera]\nsource = "usb"\n' "$tmp/bad.conf:2: camera.source: must be one of sim, v4l2, replay"
expect '\n[daemon]\n\nmax_clients = -1\n' "$tmp/bad.conf:4: daemon.max_clients"
expect '[display]\nkind = "kms"\nfoo = 1\n' "$tmp/bad.conf:3: display.foo: unknown key"
expect '[camera\n' "$tmp/bad.conf:1"
"$bin/keystoned" --check-config "$tmp/missing.conf" 2>"$tmp/err" && fail "missing file accepted"
grep -q "missing.conf" "$tmp/err" || fail "missing file not named"
echo "check-config: ok"
