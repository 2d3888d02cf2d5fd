#!/bin/sh
# Numbers read from files are checked against the range that makes sense
# where they are read: scene.yml (frame rate, green frame, content size),
# calibration.yml (image sizes), the configuration (frame rate, sizes,
# counts). Each bad value gets "FILE: KEY: reason" and exit status 1, from
# keystoned --replay and from the daemon replaying the scene (whose frame
# period once divided by zero: SIGFPE, exit 136).
set -u
bin=$1
[ -x "$bin/keystoned" ] && [ -x "$bin/keystone-tool" ] || { echo "SKIP: keystoned or keystone-tool not built"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$bin/keystone-tool" sim --scenario still --out "$tmp/scene" --frames 3 --size 320x240 >/dev/null ||
    fail "keystone-tool sim failed"

# run WHAT PATTERN COMMAND...: exit status 1 and PATTERN in the message.
run() {
    what=$1 pattern=$2
    shift 2
    "$@" >/dev/null 2>"$tmp/err"
    rc=$?
    [ $rc -eq 1 ] || fail "$what: exit status $rc, not 1: $(cat "$tmp/err")"
    grep -qF -- "$pattern" "$tmp/err" || fail "$what: message lacks '$pattern': $(cat "$tmp/err")"
}

# scene_value KEY VALUE PATTERN: the scene with KEY set to VALUE fails so,
# both ways it can be played.
scene_value() {
    rm -rf "$tmp/bad"
    cp -r "$tmp/scene" "$tmp/bad"
    sed -i "s/^$1:.*/$1: $2/" "$tmp/bad/scene.yml"
    grep -q "^$1: $2\$" "$tmp/bad/scene.yml" || fail "scene.yml has no $1 to change"
    run "--replay, $1: $2" "$tmp/bad/scene.yml: $1: $3" "$bin/keystoned" --replay "$tmp/bad" --trace "$tmp/trace"
    cat >"$tmp/replay.conf" <<CONF
[daemon]
state_directory = "$tmp/state"
socket = "$tmp/control.sock"
watchdog = false
[camera]
source = "replay"
replay_dir = "$tmp/bad"
CONF
    run "daemon, $1: $2" "$tmp/bad/scene.yml: $1: $3" "$bin/keystoned" --config "$tmp/replay.conf"
}
scene_value frame_rate 2.0e+07 "must be between 1 and 240, got 2e+07"
scene_value frame_rate 0.01 "must be between 1 and 240"
scene_value frame_rate .nan "not finite"
scene_value green_frame_px 100000 "must be between 1 and 200, got 100000"
scene_value content_width 0 "must be between 16 and 8192, got 0"
scene_value content_height 2000000000 "must be between 16 and 8192"

# calibration.yml: image sizes.
rm -rf "$tmp/bad"
cp -r "$tmp/scene" "$tmp/bad"
sed -i 's/^projector_width:.*/projector_width: 1000000/' "$tmp/bad/calibration.yml"
run "calibration projector_width" "$tmp/bad/calibration.yml: projector_width: must be at most 16384" \
    "$bin/keystoned" --replay "$tmp/bad" --trace "$tmp/trace"

# The configuration: one key of each kind of number.
conf() {  # conf TEXT PATTERN
    printf '%b' "$1" >"$tmp/bad.conf"
    run "config: $1" "$tmp/bad.conf:$2" "$bin/keystoned" --check-config "$tmp/bad.conf"
}
conf '[camera]\nframe_rate = 2.0e+07\n' "2: camera.frame_rate: must be between 1 and 240"
conf '[camera]\nwidth = 100000\n' "2: camera.width: must be between 16 and 8192"
conf '[content]\ngreen_frame_px = 0\n' "2: content.green_frame_px: must be between 1 and 200"
conf '[sim]\nnoise = -1.0\n' "2: sim.noise: must be between 0 and 100"
conf '[sim]\nframes = 10000000\n' "2: sim.frames: must be between 0 and 1000000"
conf '[daemon]\nmax_clients = 0\n' "2: daemon.max_clients: must be between 1"
echo "file ranges: ok"
