#!/bin/sh
# keystonectl against a running keystoned on the simulated rig: output,
# --json, exit codes (0 ok, 1 error reply, 2 usage, 3 cannot connect), and
# SIGTERM ending the daemon with status 0 and the socket gone.
set -u
bin=$1
src=$(cd "$(dirname "$0")/../.." && pwd)
[ -x "$bin/keystoned" ] && [ -x "$bin/keystonectl" ] || { echo "SKIP: keystoned/keystonectl not built"; exit 77; }
tmp=$(mktemp -d)
pid=
cleanup() {
    [ -n "$pid" ] && kill -9 "$pid" 2>/dev/null
    rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; [ -f "$tmp/log" ] && sed 's/^/  daemon: /' "$tmp/log" >&2; exit 1; }
sock=$tmp/control.sock
ctl() { "$bin/keystonectl" --socket "$sock" "$@"; }

ctl status >/dev/null 2>&1
[ $? -eq 3 ] || fail "status without a daemon should exit 3"
ctl >/dev/null 2>&1
[ $? -eq 2 ] || fail "no command should exit 2"
ctl frobnicate >/dev/null 2>&1
[ $? -eq 2 ] || fail "unknown command should exit 2"

mkdir "$tmp/state"
STATE_DIRECTORY=$tmp/state "$bin/keystoned" --config "$src/config/sim.conf" --socket "$sock" 2>"$tmp/log" &
pid=$!
i=0
until ctl status >/dev/null 2>&1; do
    i=$((i + 1))
    [ $i -lt 300 ] || fail "daemon did not come up"
    kill -0 "$pid" 2>/dev/null || fail "daemon exited"
    sleep 0.1
done

ctl status | grep -q '^state: ' || fail "human status lacks 'state:'"
ctl --json status | grep -q '"ok":true' || fail "--json status is not an ok reply"
[ "$(ctl pause)" = "paused" ] || fail "pause did not say paused"
ctl --json status | grep -q '"state":"paused"' || fail "status not paused after pause"
ctl resume >/dev/null || fail "resume failed"
ctl recalibrate | grep -q searching || fail "recalibrate did not say searching"
ctl content pattern grid >/dev/null || fail "content pattern grid failed"
ctl content pattern zebra 2>/dev/null
[ $? -eq 1 ] || fail "unknown pattern should exit 1"
ctl content image /nonexistent.png 2>"$tmp/err"
[ $? -eq 1 ] || fail "missing image should exit 1"
grep -q "/nonexistent.png" "$tmp/err" || fail "error does not name the file: $(cat "$tmp/err")"
# A capture device that is none: refused, naming it and why; the content
# shown stays the grid.
ctl content capture /nonexistent-video 2>"$tmp/err"
[ $? -eq 1 ] || fail "a missing capture device should exit 1"
grep -q "Failed to open /nonexistent-video: No such file or directory" "$tmp/err" ||
    fail "missing device: $(cat "$tmp/err")"
ctl content capture /dev/null 2>"$tmp/err"
[ $? -eq 1 ] || fail "/dev/null as a capture device should exit 1"
grep -q "/dev/null: not a V4L2 device" "$tmp/err" || fail "/dev/null: $(cat "$tmp/err")"
: >"$tmp/plain"
ctl content capture "$tmp/plain" 2>"$tmp/err"
[ $? -eq 1 ] || fail "a plain file as a capture device should exit 1"
grep -q "not a character device" "$tmp/err" || fail "plain file: $(cat "$tmp/err")"
ctl --json status | grep -q '"content":{"kind":"pattern","size":\[[0-9]*,[0-9]*\],"value":"grid"}' ||
    fail "a refused capture changed the content: $(ctl --json status)"
ctl snapshot "$tmp/snap" >/dev/null || fail "snapshot failed"
[ -s "$tmp/snap/camera.png" ] && [ -s "$tmp/snap/output.png" ] || fail "snapshot files missing"
ctl subscribe --count 1 --json | grep -q '"subscribed":true' || fail "subscribe did not confirm"

kill -TERM "$pid"
wait "$pid"
rc=$?
pid=
[ $rc -eq 0 ] || fail "SIGTERM exit status $rc"
[ ! -e "$sock" ] || fail "socket left behind"
echo "keystonectl: ok"
