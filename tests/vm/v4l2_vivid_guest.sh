#!/bin/sh
# The guest half of tests/vm/v4l2_vivid.sh, run as root in the qemu guest of
# scripts/vm/run-in-vm: vivid as a camera fed with a simulated frame, then
# the project's V4L2 source and keystoned on it.
#
# usage: v4l2_vivid_guest.sh BIN DIR
#   BIN: keystoned, keystonectl, vivid_frames (and test_daemon, run when
#   there); DIR (writable): frame.png, frame.yuyv and calibration.yml in,
#   the logs out.
set -u
bin=$1
dir=$2
src=$(cd "$(dirname "$0")/../.." && pwd)
feeder=
daemon=
cleanup() {
    [ -n "$daemon" ] && kill -9 "$daemon" 2>/dev/null
    [ -n "$feeder" ] && kill "$feeder" 2>/dev/null
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; exit 1; }
# Seconds since the guest booted, to see where a slow run spends its time.
step() { echo "guest [$(cut -d" " -f1 /proc/uptime) s]: $*"; }
# keystonectl's 10 s, longer for a slower build (KEYSTONE_TIME_FACTOR,
# scripts/vm/run-in-vm); a --timeout given to ctl still wins.
ctl() { "$bin/keystonectl" --socket /run/keystoned.sock --timeout $((10 * ${KEYSTONE_TIME_FACTOR:-1})) "$@"; }

# One capture node and one output node, joined by the HDMI loop: what is
# written to the output comes back on the capture at the same timings and
# format. osd_text_mode=2 keeps vivid's text off the picture.
modprobe vivid n_devs=1 node_types=0x101 || fail "modprobe vivid"
cap=/dev/video0
out=/dev/video1
v4l2-ctl -d $cap --info | grep -q 'Video Capture' || fail "$cap is not vivid's capture node"
v4l2-ctl -d $out --info | grep -q 'Video Output' || fail "$out is not vivid's output node"
v4l2-ctl -d $cap --set-input 3 >/dev/null || fail "select the HDMI input of $cap"
v4l2-ctl -d $out --set-output 1 >/dev/null || fail "select the HDMI output of $out"
# DV preset 0 is CEA-861 640x480p59.94, the size of the simulated camera.
for node in $cap $out; do
    v4l2-ctl -d "$node" --set-dv-bt-timings index=0 >/dev/null || fail "set DV timings on $node"
done
v4l2-ctl -d $out --set-fmt-video-out width=640,height=480,pixelformat=YUYV || fail "set the format of $out"
v4l2-ctl -d $cap --set-fmt-video width=640,height=480,pixelformat=YUYV || fail "set the format of $cap"
v4l2-ctl -d $cap --set-ctrl loop_video=1,osd_text_mode=2 || fail "enable the loop on $cap"

# The feeder streams the one frame for as long as the test runs: when the
# output stops, the capture falls back to noise.
v4l2-ctl -d $out --stream-out-mmap 4 --stream-from "$dir/frame.yuyv" --stream-loop >"$dir/feeder.log" 2>&1 &
feeder=$!

step "capture through V4l2Source"
"$bin/vivid_frames" capture $cap "$dir/frame.png" "$dir/frame.yuyv" 30 || fail "V4l2Source did not deliver the fed frame"
kill -0 $feeder 2>/dev/null || fail "the feeder stopped: $(cat "$dir/feeder.log")"

# The unit test that skips on machines without a camera, here with one.
if [ -x "$bin/test_daemon" ]; then
    step "test_daemon --gtest_filter=V4l2Source.*"
    "$bin/test_daemon" --gtest_filter='V4l2Source.*' >"$dir/gtest.log" 2>&1 || fail "$(cat "$dir/gtest.log")"
    grep -q '^\[       OK \] V4l2Source.CapturesAFrame' "$dir/gtest.log" ||
        fail "V4l2Source.CapturesAFrame did not pass: $(cat "$dir/gtest.log")"
fi

# keystoned on vivid, calibrated as the simulated rig that drew the frame:
# the frame shows the green border, so the tracker locks onto it.
step "keystoned on $cap"
mkdir -p /var/lib/keystoned
cp "$dir/calibration.yml" /var/lib/keystoned/calibration.yml
cp "$src/tests/vm/vivid.conf" "$dir/vivid.conf"
STATE_DIRECTORY=/var/lib/keystoned "$bin/keystoned" --config "$dir/vivid.conf" \
    --socket /run/keystoned.sock 2>"$dir/keystoned.log" &
daemon=$!
# Start-up alone takes some 20 s on an emulated CPU (libraries over 9p, the
# first frames): allow two minutes.
deadline=$(($(date +%s) + 120))
state=
while [ "$(date +%s)" -lt $deadline ]; do
    kill -0 $daemon 2>/dev/null || fail "keystoned exited: $(cat "$dir/keystoned.log")"
    state=$(ctl status 2>/dev/null | sed -n 's/^state: *//p')
    [ "$state" = tracking ] && break
    sleep 0.2
done
[ "$state" = tracking ] || fail "keystoned did not reach tracking (last state '$state'): $(cat "$dir/keystoned.log")"
ctl status
ctl status | grep -q "^source: *v4l2 /dev/video0 640x480 YUYV$" ||
    fail "status does not name the vivid camera: $(ctl status)"
ctl status | grep -q "^calibrated: *yes" || fail "keystoned did not load calibration.yml"

# The rate is the driver's: vivid's HDMI input runs at its DV timings'
# 59.94 Hz whatever the configuration asks (30), and says so when asked
# back (G_PARM); frames carry the driver's monotonic timestamps.
camera() { ctl --json status | python3 -c "import json,sys; print(json.load(sys.stdin)['camera']$1)"; }
rate=$(camera "['frame_rate']") || fail "status has no camera.frame_rate: $(ctl --json status)"
python3 -c "import sys; sys.exit(0 if abs($rate - 59.94) < 0.01 else 1)" || fail "camera.frame_rate is $rate, not vivid's 59.94"
[ "$(camera "['timestamps']")" = driver ] || fail "frames are not stamped by the driver: $(ctl --json status)"
[ "$(camera "['format']")" = yuyv ] || fail "camera.format is not yuyv"
# A recording is labelled with the rate the camera runs at.
ctl record start "$dir/rec" >/dev/null || fail "record start"
sleep 1
ctl --timeout 120 record stop >/dev/null || fail "record stop"
grep -q "^frame_rate: 5.994" "$dir/rec/scene.yml" || fail "the recording is not labelled 59.94 fps: $(cat "$dir/rec/scene.yml")"
# SIGHUP with another rate: asked of the driver again (vivid's HDMI input
# takes the request and stays at its timings' rate) or named
# restart-needed; either way status reports what the driver runs at.
sed -i 's/^frame_rate = 30$/frame_rate = 25/' "$dir/vivid.conf"
kill -HUP $daemon
deadline=$(($(date +%s) + 20))
until grep -q "camera.frame_rate" "$dir/keystoned.log"; do
    [ "$(date +%s)" -lt $deadline ] || fail "SIGHUP with a new frame rate left no word in the log: $(cat "$dir/keystoned.log")"
    sleep 0.2
done
grep -q "camera.frame_rate 25 asked, the driver runs at 59.94\|camera.frame_rate takes effect on restart" "$dir/keystoned.log" ||
    fail "the new rate is neither applied nor named restart-needed: $(grep camera.frame_rate "$dir/keystoned.log")"
rate=$(camera "['frame_rate']")
python3 -c "import sys; sys.exit(0 if abs($rate - 59.94) < 0.01 else 1)" || fail "camera.frame_rate is $rate after the reload, not what the driver runs at"
kill -TERM $daemon
wait $daemon
rc=$?
daemon=
[ $rc -eq 0 ] || fail "keystoned exited $rc on SIGTERM: $(cat "$dir/keystoned.log")"
step "ok"
