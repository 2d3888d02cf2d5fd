#!/bin/sh
# The guest half of tests/vm/kms_virtio_gpu.sh, run as root in the qemu
# guest of scripts/vm/run-in-vm, which has a virtio-gpu-pci device:
# virtio-gpu's KMS device, keystoned --list-displays on it, then the KMS
# tests of test_drivers, none of which may skip here.
#
# usage: kms_virtio_gpu_guest.sh BIN   (BIN: keystoned, test_drivers, test_daemon)
set -u
bin=$1
. "$(dirname "$0")/virtio_gpu.sh"
# Seconds since the guest booted, to see where a slow run spends its time.
step() { echo "guest [$(cut -d" " -f1 /proc/uptime) s]: $*"; }

virtio_gpu_card
# The kernel's own view first, so that a failure below is keystoned's.
status=$(cat /sys/class/drm/card0-Virtual-1/status 2>/dev/null)
[ "$status" = connected ] || fail "virtio-gpu's Virtual-1 connector is '${status:-missing}', not connected"

step "keystoned --list-displays"
"$bin/keystoned" --list-displays >/tmp/displays 2>&1 || fail "keystoned --list-displays: $(cat /tmp/displays)"
cat /tmp/displays
grep -q 'Virtual-1' /tmp/displays || fail "keystoned --list-displays does not list Virtual-1"

# The daemon's output path (KmsOutput on the event loop) through a loss of
# the DRM master: flips must arrive again after the recovery. Before the
# unplug test below, while the card is as it booted.
step "test_daemon --gtest_filter='KmsOutput*'"
"$bin/test_daemon" --gtest_filter='KmsOutput*' >/tmp/gtest_daemon.log 2>&1
rc=$?
cat /tmp/gtest_daemon.log
[ $rc -eq 0 ] || fail "test_daemon --gtest_filter='KmsOutput*' exited $rc"
grep -q '^\[       OK \] KmsOutput.FlipsAgainAfterTheMasterComesBack ' /tmp/gtest_daemon.log ||
    fail "KmsOutput.FlipsAgainAfterTheMasterComesBack did not pass"

# vgem, a second (render-only) card after virtio-gpu's, provides the fence
# with which the EBUSY test holds a commit in flight. The unplug test may
# remove virtio-gpu's PCI device here: the guest is thrown away after.
modprobe vgem || fail "modprobe vgem"
step "test_drivers --gtest_filter='Kms*'"
KEYSTONE_TEST_KMS_UNPLUG=1 "$bin/test_drivers" --gtest_filter='Kms*' >/tmp/gtest.log 2>&1
rc=$?
cat /tmp/gtest.log
[ $rc -eq 0 ] || fail "test_drivers --gtest_filter='Kms*' exited $rc"
grep '^\[  SKIPPED \] Kms' /tmp/gtest.log && fail "KMS tests skipped on a machine with a card"
for t in KmsDevice.DescribesTheRealCards KmsDisplay.SetsTheModeAndFlips \
    KmsDisplayFaults.LosesTheMasterAndTakesItBack KmsDisplayFaults.CommitsAgainWhileTheKernelIsBusy \
    KmsDisplayFaults.SurvivesTheCardBeingUnplugged KmsDisplayTeardown.StartsNoFrameWhileDestroyed; do
    grep -q "^\[       OK \] $t " /tmp/gtest.log || fail "$t did not pass"
done
step "ok"
