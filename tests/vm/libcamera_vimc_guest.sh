#!/bin/sh
# The guest half of tests/vm/libcamera_vimc.sh: vimc loaded, libcamera's
# source and keystoned on it, the module removed and loaded again.
#
# usage: libcamera_vimc_guest.sh BIN DIR   (DIR writable: logs)
set -u
bin=$1
dir=$2
src=$(cd "$(dirname "$0")/../.." && pwd)
daemon=
trap '[ -n "$daemon" ] && kill -9 "$daemon" 2>/dev/null' EXIT
fail() { echo "FAIL: $*"; exit 1; }
step() { echo "guest [$(cut -d" " -f1 /proc/uptime) s]: $*"; }
# keystonectl's 10 s, longer for a slower build (KEYSTONE_TIME_FACTOR,
# scripts/vm/run-in-vm); a --timeout given to ctl still wins.
ctl() { "$bin/keystonectl" --socket /run/keystoned.sock --timeout $((10 * ${KEYSTONE_TIME_FACTOR:-1})) "$@"; }
# libcamera logs warnings only; its IPA modules are found where Debian put them.
export LIBCAMERA_LOG_LEVELS="*:WARN"

# libcamera hears of cameras coming and going from udev: its daemon runs
# here as on a board (device nodes come from devtmpfs).
udevd=$(command -v systemd-udevd || echo /lib/systemd/systemd-udevd)
"$udevd" --daemon >/dev/null 2>&1 || fail "cannot start $udevd"
modprobe vimc || fail "modprobe vimc"
for _ in 1 2 3 4 5 6 7 8 9 10; do [ -e /dev/media0 ] && break; sleep 0.5; done
[ -e /dev/media0 ] || fail "vimc made no /dev/media0"

step "keystoned --list-cameras"
"$bin/keystoned" --list-cameras >"$dir/list.txt" 2>&1 || fail "--list-cameras: $(cat "$dir/list.txt")"
cat "$dir/list.txt"
grep -q '^libcamera platform/vimc.0 Sensor B' "$dir/list.txt" || fail "--list-cameras does not list vimc's Sensor B"

step "test_daemon --gtest_filter=LibcameraSource.*"
"$bin/test_daemon" --gtest_filter='LibcameraSource.*' >"$dir/gtest.log" 2>&1 || fail "$(cat "$dir/gtest.log")"
cat "$dir/gtest.log" | grep -v '^\[ *\(RUN\|OK\) *\]' | tail -n 5
grep -q '^\[       OK \] LibcameraSource.StreamsFramesAndLocksAfterSettling' "$dir/gtest.log" ||
    fail "LibcameraSource.StreamsFramesAndLocksAfterSettling did not pass: $(cat "$dir/gtest.log")"

step "keystoned on libcamera"
mkdir -p /var/lib/keystoned
STATE_DIRECTORY=/var/lib/keystoned "$bin/keystoned" --config "$src/tests/vm/vimc.conf" \
    --socket /run/keystoned.sock 2>"$dir/keystoned.log" &
daemon=$!
wait_status() {  # PATTERN SECONDS: until `status` has a line matching PATTERN
    deadline=$(($(date +%s) + $2))
    while [ "$(date +%s)" -lt $deadline ]; do
        kill -0 $daemon 2>/dev/null || fail "keystoned exited: $(cat "$dir/keystoned.log")"
        ctl status 2>/dev/null | grep -q "$1" && return 0
        sleep 0.3
    done
    fail "no '$1' in status after $2 s: $(ctl status 2>&1); log: $(cat "$dir/keystoned.log")"
}
frames() { ctl --json status 2>/dev/null | sed -n 's/.*"frames_processed": *\([0-9]*\).*/\1/p'; }
wait_status "^source: *libcamera platform/vimc.0 Sensor B" 90
f0=$(frames)
sleep 2
f1=$(frames)
[ "${f1:-0}" -gt "${f0:-0}" ] || fail "keystoned processes no frames from vimc ($f0 -> $f1)"

# The device unbound from its driver is what an unplug does; bound again,
# it is a new camera to libcamera.
step "unbind vimc.0"
echo vimc.0 >/sys/bus/platform/drivers/vimc/unbind || fail "unbind vimc.0"
wait_status "^source: *none" 30
ctl status | grep -q "no camera\|removed\|went away\|delivered nothing" ||
    fail "status does not say the camera is gone: $(ctl status)"
sleep 1
ctl status >/dev/null || fail "the socket stopped answering with the camera gone"
step "bind vimc.0 again"
echo vimc.0 >/sys/bus/platform/drivers/vimc/bind || fail "bind vimc.0"
wait_status "^source: *libcamera platform/vimc.0 Sensor B" 60
f2=$(frames)
sleep 2
f3=$(frames)
[ "${f3:-0}" -gt "${f2:-0}" ] || fail "keystoned processes no frames after vimc came back ($f2 -> $f3)"
grep -q "camera back" "$dir/keystoned.log" || fail "the log does not say the camera came back"
kill -TERM $daemon
wait $daemon
rc=$?
daemon=
[ $rc -eq 0 ] || fail "keystoned exited $rc on SIGTERM: $(cat "$dir/keystoned.log")"
step "ok"
