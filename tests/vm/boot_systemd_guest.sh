#!/bin/sh
# The guest half of tests/vm/boot_systemd.sh, run by systemd (PID 1) as
# vm-command.service once multi-user.target is up.
#
# usage: boot_systemd_guest.sh DIR   (DIR: frame.png, frame.yuyv,
# calibration.yml, offline-score in; logs out)
set -u
dir=$1
feeder=
trap '[ -n "$feeder" ] && kill "$feeder" 2>/dev/null' EXIT
fail() {
    echo "FAIL: $*"
    journalctl -b -u keystoned.service -u keystoned.socket --no-pager 2>&1 | tail -n 30
    exit 1
}
step() { echo "guest [$(cut -d" " -f1 /proc/uptime) s]: $*"; }
ctl() { keystonectl --timeout 5 "$@"; }
field() { ctl --json status | python3 -c "import json,sys; j=json.load(sys.stdin); print($1)"; }
wait_for() {  # SECONDS DESCRIPTION COMMAND...: until COMMAND succeeds
    seconds=$1 what=$2
    shift 2
    deadline=$(($(date +%s) + seconds))
    until "$@" >/dev/null 2>&1; do
        [ "$(date +%s)" -lt $deadline ] || fail "$what (after $seconds s)"
        sleep 0.5
    done
}
tracking() { [ "$(field "j['state']")" = tracking ]; }
vivid_up() {
    modprobe vivid n_devs=1 node_types=0x101 || fail "modprobe vivid"
    wait_for 10 "udev gave /dev/video0 to the video group" sh -c 'ls -l /dev/video0 | grep -q " video "'
    v4l2-ctl -d /dev/video0 --set-input 3 >/dev/null && v4l2-ctl -d /dev/video1 --set-output 1 >/dev/null &&
        v4l2-ctl -d /dev/video0 --set-dv-bt-timings index=0 >/dev/null &&
        v4l2-ctl -d /dev/video1 --set-dv-bt-timings index=0 >/dev/null &&
        v4l2-ctl -d /dev/video1 --set-fmt-video-out width=640,height=480,pixelformat=YUYV &&
        v4l2-ctl -d /dev/video0 --set-fmt-video width=640,height=480,pixelformat=YUYV &&
        v4l2-ctl -d /dev/video0 --set-ctrl loop_video=1,osd_text_mode=2 || fail "set vivid up"
    v4l2-ctl -d /dev/video1 --stream-out-mmap 4 --stream-from "$dir/frame.yuyv" --stream-loop >"$dir/feeder.log" 2>&1 &
    feeder=$!
}

step "systemd is up: $(systemctl is-system-running 2>&1)"
[ "$(cat /proc/1/comm)" = systemd ] || fail "PID 1 is $(cat /proc/1/comm), not systemd"
[ "$(systemctl is-active keystoned.socket)" = active ] || fail "keystoned.socket is not listening"
[ "$(systemctl is-active keystoned.service)" != active ] || fail "keystoned runs before anyone connected"
install -d -o keystoned -g keystoned -m 0750 /var/lib/keystoned
install -o keystoned -g keystoned -m 0640 "$dir/calibration.yml" /var/lib/keystoned/calibration.yml

step "keystonectl status through the socket starts keystoned (no camera yet)"
wait_for 120 "keystonectl status answered through the socket-activated socket" ctl status
[ "$(systemctl is-active keystoned.service)" = active ] || fail "keystoned answered but the unit is not active (READY)"
ctl status
[ "$(field "j['source']")" = none ] || fail "a camera is there before vivid was loaded"
systemctl status keystoned.service --no-pager | grep -q "waiting for camera" || fail "STATUS= does not say it waits for the camera"

step "vivid appears"
vivid_up
wait_for 120 "keystoned tracks the vivid camera" tracking
ctl status

step "watchdog: SIGSTOP"
pid=$(systemctl show -p MainPID --value keystoned.service)
restarts=$(systemctl show -p NRestarts --value keystoned.service)
t0=$(date +%s)
kill -STOP "$pid"
# WatchdogSec=10, RestartSec=2, and a start on an emulated CPU.
wait_for 90 "systemd restarted keystoned after SIGSTOP" sh -c \
    "[ \"\$(systemctl show -p MainPID --value keystoned.service)\" != $pid ] && [ \"\$(systemctl is-active keystoned.service)\" = active ]"
t1=$(date +%s)
[ "$(systemctl show -p NRestarts --value keystoned.service)" -gt "$restarts" ] || fail "NRestarts did not grow"
journalctl -b -u keystoned.service --no-pager | grep -qi "watchdog timeout" || fail "the journal names no watchdog timeout"
step "restarted after $((t1 - t0)) s"
wait_for 120 "keystoned tracks again after the restart" tracking

step "camera unplugged (unbind vivid.0)"
kill "$feeder" 2>/dev/null
wait "$feeder" 2>/dev/null
feeder=
echo vivid.0 >/sys/bus/platform/drivers/vivid/unbind || fail "unbind vivid.0"
wait_for 30 "status says the camera is gone" sh -c "keystonectl --json status | grep -q '\"source\": *\"none\"'"
ctl status
[ "$(systemctl is-active keystoned.service)" = active ] || fail "keystoned stopped with the camera"
# keystoned let go of the node: the module can go, and come back with
# the same set-up as at boot.
rmmod vivid || fail "rmmod vivid: $(lsmod | grep vivid)"
vivid_up
wait_for 120 "keystoned tracks again after the camera came back" tracking

step "systemd-analyze security"
online=$(systemd-analyze security keystoned.service 2>/dev/null |
    sed -n 's/.*Overall exposure level for keystoned.service: \([0-9.]*\).*/\1/p')
offline=$(cat "$dir/offline-score")
echo "exposure: booted $online, offline $offline"
[ -n "$online" ] && [ "$online" = "$offline" ] || fail "the booted unit scores '$online', the offline check '$offline'"
step "ok"
