#!/bin/sh
# One version everywhere: keystoned, keystonectl and keystone-tool --version,
# the status reply of a running daemon, the newest entry of NEWS and of
# debian/changelog (its upstream part) all carry the project's version.
#
# usage: sh tests/cli/version.sh BUILD_DIR/bin
set -u
bin=${1:?usage: version.sh BUILD_DIR/bin}
src=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d) || exit 1
pid=
cleanup() {
    [ -n "$pid" ] && kill -9 "$pid" 2>/dev/null
    rm -rf "$tmp"
}
trap cleanup EXIT INT TERM
fail() { echo "FAIL: $*"; [ -f "$tmp/log" ] && sed 's/^/  daemon: /' "$tmp/log"; exit 1; }

version=$("$bin/keystoned" --version) || fail "keystoned --version exited $?"
version=${version#keystoned }
echo "$version" | grep -qE '^[0-9]+\.[0-9]+\.[0-9]+$' || fail "keystoned --version: '$version' is not X.Y.Z"
for prog in keystonectl keystone-tool; do
    got=$("$bin/$prog" --version) || fail "$prog --version exited $?"
    [ "$got" = "$prog $version" ] || fail "$prog --version says '$got', keystoned says $version"
done

news=$(sed -n 's/^keystoned \([^ ]*\) .*/\1/p' "$src/NEWS" | head -1)
[ "$news" = "$version" ] || fail "NEWS's newest entry is '$news', the programs say $version"
deb=$(sed -n '1s/^keystoned (\([^)]*\)).*/\1/p' "$src/debian/changelog")
[ "${deb%-*}" = "$version" ] || fail "debian/changelog's newest entry is '$deb', the programs say $version"

sock=$tmp/control.sock
mkdir "$tmp/state"
STATE_DIRECTORY=$tmp/state "$bin/keystoned" --config "$src/config/sim.conf" --socket "$sock" 2>"$tmp/log" &
pid=$!
i=0
until "$bin/keystonectl" --socket "$sock" --json status >"$tmp/status" 2>/dev/null; do
    i=$((i + 1))
    [ $i -lt 300 ] || fail "daemon did not come up"
    kill -0 "$pid" 2>/dev/null || fail "daemon exited"
    sleep 0.1
done
grep -qF "\"version\":\"$version\"" "$tmp/status" || fail "status reply lacks \"version\":\"$version\": $(cat "$tmp/status")"
kill -TERM "$pid"
wait "$pid"
pid=
echo "version $version: ok"
