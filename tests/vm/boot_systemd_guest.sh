#!/bin/sh
# The guest half of tests/vm/boot_systemd.sh, run by systemd (PID 1) as
# vm-command.service once the booted system is up.
#
# usage: boot_systemd_guest.sh DIR VERSION BIN
#   DIR (the share): frame.yuyv (the camera's frame), content.png in;
#   status.json, dump-request out, screen.png back from the host; for the
#   capture content capture.png (its reference frame), status-capture.json,
#   dump-request-capture out, screen-capture.png back.
#   BIN: the build's programs (vivid_frames).
set -u
dir=$1
version=$2
bin=$3
feeder=
trap '[ -n "$feeder" ] && kill "$feeder" 2>/dev/null' EXIT
fail() {
    echo "FAIL: $*"
    journalctl -b -u keystoned.service -u keystoned.socket --no-pager 2>&1 | tail -n 40
    exit 1
}
step() { echo "guest [$(cut -d" " -f1 /proc/uptime) s]: $*"; }
sock=/run/keystoned/control.sock
ctl() { keystonectl --socket $sock --timeout 60 "$@"; }
field() { ctl --json status | python3 -c "import json,sys; j=json.load(sys.stdin); print($1)"; }
wait_for() { # SECONDS DESCRIPTION COMMAND...: until COMMAND succeeds
    seconds=$1 what=$2
    shift 2
    deadline=$(($(date +%s) + seconds))
    until "$@" >/dev/null 2>&1; do
        [ "$(date +%s)" -lt $deadline ] || fail "$what (after $seconds s)"
        sleep 0.5
    done
}
tracking() { [ "$(field "j['state']")" = tracking ]; }
unit() { systemctl show -p "$1" --value keystoned.service; }
vivid_up() {
    # Two instances (both of the one platform device vivid.0): the camera's
    # loop (capture /dev/video0, output /dev/video1), and a capture device
    # of its own (/dev/video2, its test pattern) as a live content input.
    modprobe vivid n_devs=2 node_types=0x101,0x1 || fail "modprobe vivid"
    udevadm settle
    [ -c /dev/video0 ] && [ -c /dev/video1 ] && [ -c /dev/video2 ] ||
        fail "vivid made no /dev/video0, /dev/video1 and /dev/video2"
    v4l2-ctl -d /dev/video0 --set-input 3 >/dev/null && v4l2-ctl -d /dev/video1 --set-output 1 >/dev/null &&
        v4l2-ctl -d /dev/video0 --set-dv-bt-timings index=0 >/dev/null &&
        v4l2-ctl -d /dev/video1 --set-dv-bt-timings index=0 >/dev/null &&
        v4l2-ctl -d /dev/video1 --set-fmt-video-out width=640,height=480,pixelformat=YUYV &&
        v4l2-ctl -d /dev/video0 --set-fmt-video width=640,height=480,pixelformat=YUYV &&
        v4l2-ctl -d /dev/video0 --set-ctrl loop_video=1,osd_text_mode=2 &&
        v4l2-ctl -d /dev/video2 --set-fmt-video width=640,height=360,pixelformat=YUYV &&
        v4l2-ctl -d /dev/video2 --set-ctrl osd_text_mode=2 || fail "set vivid up"
    v4l2-ctl -d /dev/video1 --stream-out-mmap 4 --stream-from "$dir/frame.yuyv" --stream-loop >"$dir/feeder.log" 2>&1 &
    feeder=$!
    # Plugged in: the node becomes the video group's, as udev has it.
    chgrp video /dev/video0 /dev/video2 && chmod 0660 /dev/video0 /dev/video2 ||
        fail "give /dev/video0 and /dev/video2 to the video group"
}
vivid_down() {
    kill "$feeder" 2>/dev/null
    wait "$feeder" 2>/dev/null
    feeder=
}

read -r t0 t1 </run/vm-debs-installed 2>/dev/null &&
    step "the packages were installed by dpkg at ${t0}-${t1} s, before systemd started"
step "booted: $(systemctl is-system-running 2>&1)"
[ "$(cat /proc/1/comm)" = systemd ] || fail "PID 1 is $(cat /proc/1/comm), not systemd"

# 1. The package, installed before the boot, enabled its units and the
# boot started them: keystoned.service from multi-user.target, with no
# camera yet, and READY (active) all the same.
[ "$(dpkg-query -W -f='${Status} ${Version}' keystoned)" = "install ok installed $version" ] ||
    fail "keystoned $version is not installed: $(dpkg-query -W keystoned 2>&1)"
for u in keystoned.service keystoned.socket; do
    [ "$(systemctl is-enabled $u)" = enabled ] || fail "$u is $(systemctl is-enabled $u 2>&1), not enabled"
done
[ "$(systemctl is-active keystoned.socket)" = active ] || fail "keystoned.socket is not listening"
wait_for 200 "keystoned.service active (READY) after the boot" sh -c '[ "$(systemctl is-active keystoned.service)" = active ]'
[ "$(unit NRestarts)" = 0 ] || fail "keystoned restarted $(unit NRestarts) times during the boot"
ctl status
[ "$(field "j['source']")" = none ] || fail "a camera is there before vivid was loaded"
[ "$(field "j['state']")" = no_camera ] || fail "state $(field "j['state']") before vivid was loaded, not no_camera"
[ "$(field "j['version']")" = "$version" ] || fail "status names another version"
systemctl status keystoned.service --no-pager | grep -q "waiting for camera" ||
    fail "STATUS= does not say it waits for the camera: $(systemctl status keystoned.service --no-pager)"
# The socket is the unit's (mode 0660, group keystone): a member of the
# group gets through, another user does not.
setpriv --reuid=keystone-tester --regid=keystone-tester --init-groups keystonectl --socket $sock status >/dev/null ||
    fail "a member of the keystone group cannot use the socket: $(ls -ld /run/keystoned $sock)"
setpriv --reuid=nobody --regid=nogroup --clear-groups keystonectl --socket $sock status >/dev/null 2>&1 &&
    fail "nobody can use the socket: $(ls -ld /run/keystoned $sock)"
step "the boot started keystoned (READY at $(($(unit ActiveEnterTimestampMonotonic) / 1000000)) s), which waits for its camera"

# 2. The camera appears; keystoned opens it and tracks the frame it sees.
vivid_up
wait_for 120 "keystoned tracks the vivid camera" tracking
ctl status | grep -q "^source: *v4l2 /dev/video0 640x480 YUYV$" || fail "status does not name the vivid camera: $(ctl status)"
field "j['display']" | grep -q "^kms /dev/dri/card0 Virtual-1 " ||
    fail "the display is not virtio-gpu's Virtual-1 on KMS: $(field "j['display']")"
step "tracking"

# 3. The V4L2 -> tracker -> GL -> KMS path: the content through the
# correction it holds while paused, on virtio-gpu's plane. The host takes a
# screendump and compares it with the expected pre-warp (screen_check).
ctl content image "$dir/content.png" >/dev/null || fail "content image: $(ctl content image "$dir/content.png" 2>&1)"
ctl pause >/dev/null || fail "pause"
sleep 2
ctl --json status >"$dir/status.json" || fail "status"
grep -q '"state": *"paused"' "$dir/status.json" || fail "not paused: $(cat "$dir/status.json")"
touch "$dir/dump-request"
wait_for 60 "the host's screendump" test -s "$dir/screen.done"
# The correction shown did not change while the host looked.
ctl --json status | python3 -c "import json,sys; a=json.load(open('$dir/status.json')); b=json.load(sys.stdin); sys.exit(a['prewarp'] != b['prewarp'])" ||
    fail "the pre-warp changed during the screendump"
step "screendump taken"

# 3b. Live content: vivid's second capture device (its colour bars, the
# clock overlay off) as the content, through the same correction, still
# paused. Its reference frame is grabbed first (one stream at a time), as
# the daemon decodes it; the host compares the second screendump with it.
"$bin/vivid_frames" grab /dev/video2 "$dir/capture.png" || fail "vivid_frames grab /dev/video2"
# (a member of the control group, not of video: it cannot open the device,
# so it cannot have the daemon capture from it)
setpriv --reuid=keystone-tester --regid=keystone-tester --init-groups keystonectl --socket $sock content capture \
    /dev/video2 >/dev/null 2>&1 && fail "a client without access to /dev/video2 had the daemon capture from it"
ctl content capture /dev/video2 >/dev/null || fail "content capture: $(ctl content capture /dev/video2 2>&1)"
wait_for 60 "frames from the capture device" sh -c "[ \"\$(keystonectl --socket $sock --json status | python3 -c 'import json,sys; print(json.load(sys.stdin)[\"content\"][\"capture\"][\"frames\"] > 5)')\" = True ]"
ctl --json status >"$dir/status-capture.json" || fail "status"
# Without a copy: virtio-gpu refuses vivid's exported dma-buf (PRIME
# import: ENODEV), so the frames are captured into the GPU's own buffers
# (V4L2_MEMORY_DMABUF) and the renderer samples them where they are.
python3 -c "
import json, sys
c = json.load(open('$dir/status-capture.json'))['content']['capture']
print('capture path:', c['path'], 'zero_copy:', c['zero_copy'], 'imported:', c.get('imported_frames'),
      'copied:', c.get('copied_frames'), 'refused:', c.get('refused'))
sys.exit(not (c['path'] in ('exported-dmabuf', 'gpu-dmabuf') and c['zero_copy'] and c['imported_frames'] > 0
              and c['copied_frames'] == 0))" || fail "the capture content is not shown without a copy: $(cat "$dir/status-capture.json")"
touch "$dir/dump-request-capture"
wait_for 60 "the host's screendump of the capture content" test -s "$dir/screen-capture.done"
ctl resume >/dev/null || fail "resume"
step "capture content shown"

# 4. The camera unplugged mid-run: keystoned serves the socket, says the
# camera is gone, lets go of the node (rmmod works), and tracks again when
# it is back.
vivid_down
echo vivid.0 >/sys/bus/platform/drivers/vivid/unbind || fail "unbind vivid.0"
wait_for 30 "status says the camera is gone" sh -c "[ \"\$(keystonectl --socket $sock --json status | python3 -c 'import json,sys; j = json.load(sys.stdin); print(j[\"source\"], j[\"state\"])')\" = 'none no_camera' ]"
# The capture content's device went with it (vivid.0 is the platform
# device of both instances): the last frame stays, status says it was lost,
# and the device is let go (rmmod below).
wait_for 30 "status says the capture device is lost" sh -c "keystonectl --socket $sock --json status | python3 -c 'import json,sys; sys.exit(not json.load(sys.stdin)[\"content\"][\"capture\"].get(\"lost\"))'"
ctl status
[ "$(systemctl is-active keystoned.service)" = active ] || fail "keystoned stopped with the camera"
[ "$(unit NRestarts)" = 0 ] || fail "keystoned was restarted when the camera went"
wait_for 20 "rmmod vivid (keystoned let go of the node)" rmmod vivid
vivid_up
wait_for 120 "keystoned tracks again after the camera came back" tracking
step "tracks again after the unplug"

# systemd's own view of the unit's exposure on the booted system, against
# the offline analysis of the same unit files (the drop-in of this test
# included), and of the packaged unit alone (the README's figure). They
# differ here (0.7 booted, 0.9 offline, systemd 252): the lines that differ
# are printed; the booted system must be no more exposed than the offline
# figure says.
score() { sed -n 's/.*Overall exposure level for keystoned.service: \([0-9.]*\).*/\1/p' "$1"; }
systemd-analyze security --no-pager keystoned.service >/run/security-booted.txt 2>&1
systemd-analyze security --no-pager --offline=true keystoned.service >/run/security-offline.txt 2>&1
systemd-analyze security --no-pager --offline=true /lib/systemd/system/keystoned.service >/run/security-packaged.txt 2>&1
online=$(score /run/security-booted.txt)
offline=$(score /run/security-offline.txt)
packaged=$(score /run/security-packaged.txt)
[ -n "$online" ] && [ -n "$offline" ] && [ -n "$packaged" ] ||
    fail "systemd-analyze security gave no score: $(cat /run/security-booted.txt /run/security-offline.txt)"
if [ "$online" != "$offline" ]; then
    echo "systemd-analyze security: offline (<) and booted (>) differ in:"
    diff /run/security-offline.txt /run/security-booted.txt | grep '^[<>]' | sed 's/  */ /g'
fi
awk -v a="$online" -v b="$offline" 'BEGIN { exit !(a <= b) }' ||
    fail "systemd-analyze security: $online on the booted system, more exposed than $offline offline"
step "systemd-analyze security: $online booted, $offline offline, $packaged for the packaged unit alone"

# 5. The watchdog: stopped with SIGSTOP, keystoned stops pinging; systemd
# kills it after WatchdogSec and starts it again after RestartSec.
pid=$(unit MainPID)
# (systemctl shows them as time spans: "30s", "2s", "1min", "1min 30s";
# empty where a part is finer than a second)
seconds() {
    unit "$1" | awk '{
        t = 0
        for (i = 1; i <= NF; i++) {
            if ($i ~ /^[0-9]+h$/) t += substr($i, 1, length($i) - 1) * 3600
            else if ($i ~ /^[0-9]+min$/) t += substr($i, 1, length($i) - 3) * 60
            else if ($i ~ /^[0-9]+s$/) t += substr($i, 1, length($i) - 1)
            else exit
        }
        if (NF) print t
    }'
}
wd=$(seconds WatchdogUSec)
rs=$(seconds RestartUSec)
[ -n "$wd" ] && [ -n "$rs" ] || fail "WatchdogSec '$(unit WatchdogUSec)', RestartSec '$(unit RestartUSec)': not whole seconds"
t0=$(date +%s)
kill -STOP "$pid"
wait_for $((wd + rs + 180)) "systemd restarted keystoned after SIGSTOP" sh -c \
    "[ \"\$(systemctl show -p MainPID --value keystoned.service)\" != $pid ] && [ \"\$(systemctl is-active keystoned.service)\" = active ]"
t1=$(date +%s)
[ "$(unit NRestarts)" -ge 1 ] || fail "NRestarts did not grow"
journalctl -b -u keystoned.service --no-pager | grep -qi "watchdog timeout" || fail "the journal names no watchdog timeout"
# The kill comes WatchdogSec after the last ping, the new process RestartSec
# later; READY once it has started (which takes long on an emulated CPU).
[ $((t1 - t0)) -ge "$wd" ] || fail "restarted after $((t1 - t0)) s, before WatchdogSec=$wd"
killed=$(journalctl -b -u keystoned.service -o short-unix --no-pager | sed -n 's/^\([0-9]*\)\..*[Ww]atchdog timeout.*/\1/p' | tail -n 1)
[ -n "$killed" ] && [ $((killed - t0)) -le $((wd + 5)) ] ||
    fail "the watchdog fired $((killed - t0)) s after SIGSTOP, WatchdogSec is $wd"
wait_for 120 "keystoned tracks again after the restart" tracking
step "watchdog: killed $((killed - t0)) s after SIGSTOP, active again after $((t1 - t0)) s (WatchdogSec=$wd, RestartSec=$rs)"

# 6. Socket activation: the service stopped, the socket stays; a client's
# connection starts keystoned again, which takes over the listening socket.
systemctl stop keystoned.service || fail "systemctl stop keystoned.service"
[ "$(systemctl is-active keystoned.service)" = inactive ] || fail "keystoned.service is $(systemctl is-active keystoned.service) after stop"
[ "$(systemctl is-active keystoned.socket)" = active ] || fail "stopping the service stopped the socket"
[ -S $sock ] || fail "$sock is gone with the service: $(ls -la /run/keystoned 2>&1)"
keystonectl --socket $sock --timeout 200 status >/dev/null || fail "keystonectl status did not start keystoned through the socket"
[ "$(systemctl is-active keystoned.service)" = active ] || fail "keystoned answered but is not active"
journalctl -b -u keystoned.service --no-pager | grep -q "socket" || true
wait_for 120 "keystoned tracks after its socket activation" tracking
step "socket activation"
vivid_down
step "ok"
