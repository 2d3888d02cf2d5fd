#!/bin/sh
# The board's set-up after `apt install ./keystoned_*.deb`, run by
# run-in-vm --setup in the guest's root before it boots (tests/vm/boot_systemd.sh):
# the configuration edited for the test rig, the calibration in the state
# directory, a user of the control group, and one drop-in that only an
# emulated machine needs.
#
# usage: boot_setup.sh DIR   (DIR: keystoned.conf, calibration.yml)
set -eu
dir=$1
install -m 0644 "$dir/keystoned.conf" /etc/keystoned/keystoned.conf
# (the state directory is the package's, made by its tmpfiles snippet)
install -o keystoned -g keystoned -m 0640 "$dir/calibration.yml" /var/lib/keystoned/calibration.yml
# A member of the control group, for the socket's permissions.
useradd --system --no-create-home --groups keystone keystone-tester
# vivid's nodes appear root's alone: the test sets the camera up (input,
# timings, format, the loop) and only then gives the node to the video
# group, the moment a board's camera is plugged in. keystoned, waiting for
# its camera, would otherwise open the node first and the set-up find it
# busy.
cat >/etc/udev/rules.d/70-vivid-unplugged.rules <<'RULES'
SUBSYSTEM=="video4linux", ATTR{name}=="vivid-*", GROUP="root", MODE="0600"
RULES
# virtio-gpu has no GPU behind it: Mesa renders with llvmpipe, which
# JIT-compiles its shaders into memory it then makes executable, what
# MemoryDenyWriteExecute= forbids. A board's GPU driver compiles for the GPU
# and runs under the unit as shipped.
# And the same software renderer on an emulated CPU takes longer than the
# board's WatchdogSec=10 for its first frames (the shaders' JIT compile
# alone; 30 s were exceeded once on a loaded machine, right after the camera
# came): the watchdog is given 60 s here, and the start (libraries over 9p,
# EGL's set-up) three minutes.
mkdir -p /etc/systemd/system/keystoned.service.d
cat >/etc/systemd/system/keystoned.service.d/llvmpipe.conf <<'UNIT'
[Service]
MemoryDenyWriteExecute=no
WatchdogSec=60
TimeoutStartSec=180
UNIT
