# The README's commands. Each one installs what is missing and builds first,
# so that on a fresh Debian 12 machine `make demo` or `make test` alone works.
BUILD_TYPE ?= Release
# One build dir per build type, so that `make test BUILD_TYPE=Asan` tests a
# sanitized build and not an existing Release one in build/: build for
# Release, build-asan, build-debug, build-relwithdebinfo for the others.
BUILD_DIR ?= $(if $(filter Release,$(BUILD_TYPE)),build,build-$(shell echo '$(BUILD_TYPE)' | tr A-Z a-z))
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure build test test-vm demo demo-surface bench clean install

all: build

deps:
	./scripts/install-deps

$(BUILD_DIR)/CMakeCache.txt:
	cmake -S . -B $(BUILD_DIR) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS)

configure: deps $(BUILD_DIR)/CMakeCache.txt

build: configure
	cmake --build $(BUILD_DIR) -j$(JOBS)

# deb: the packages vm.boot_systemd installs (a no-op while the sources are
# those of the packages in DEB_DIR).
# vm.boot_systemd installs the packages of make deb where they are (make
# test-vm builds them first) and skips without them: building them would
# compile the tree a second time inside make test.
test: build
	cd $(BUILD_DIR) && KEYSTONE_DEB_DIR=$(abspath $(DEB_DIR)) ctest --output-on-failure -j$(JOBS) --timeout 600

# The qemu guests alone (tests/vm): real kernel drivers, the systemd boot.
test-vm: build deb
	cd $(BUILD_DIR) && KEYSTONE_DEB_DIR=$(abspath $(DEB_DIR)) ctest --output-on-failure -R '^vm\.' --timeout 600

demo: build
	./scripts/demo $(BUILD_DIR)

demo-surface: build
	./scripts/demo-surface $(BUILD_DIR)

bench: build
	$(BUILD_DIR)/bin/keystone-bench

install: build
	cmake --install $(BUILD_DIR)

clean:
	rm -rf $(BUILD_DIR)

# Cross builds for the ARM boards, tested on this machine under qemu user
# emulation: a Debian sysroot per architecture (scripts/make-sysroot, a no-op
# when current), a build dir configured with toolchains/<triplet>.cmake, and
# the whole CTest suite, which runs the target binaries through
# CMAKE_CROSSCOMPILING_EMULATOR. SYSROOT_DIR needs about 1.1 GB (arm64) and
# 0.8 GB (armhf); ARM_CMAKE_FLAGS apply when a build dir is first configured.
SYSROOT_DIR ?= build-sysroot
ARM_CMAKE_FLAGS ?=
ARM_CTEST_FLAGS ?=
arm_triplet_arm64 = aarch64-linux-gnu
arm_triplet_armhf = arm-linux-gnueabihf

.PHONY: test-arm64 test-armhf test-arm64-ci

test-arm64 test-armhf: test-%: deps
	./scripts/make-sysroot $* $(SYSROOT_DIR)/$*
	[ -f build-$*/CMakeCache.txt ] || cmake -S . -B build-$* -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) \
	    -DCMAKE_TOOLCHAIN_FILE=toolchains/$(arm_triplet_$*).cmake \
	    -DKEYSTONE_SYSROOT=$(abspath $(SYSROOT_DIR)/$*) $(ARM_CMAKE_FLAGS)
	cmake --build build-$* -j$(JOBS)
	cd build-$* && ctest --output-on-failure -j$(JOBS) --timeout 600 $(ARM_CTEST_FLAGS)

# What CI runs under emulation: the whole cross build, and under qemu the
# suites whose CTest labels (tests/CMakeLists.txt) match ARM_CI_LABELS.
# Left out there (ARM_CI_EXCLUDE), for CI's time: the simulator-effect gates
# and envelope cases of the tracker, the socket burst tests, the closed loop
# through the whole daemon (the tracker's own ClosedLoop stays), the surface
# mode, the live calibration, the staleness gate and `calibrate refine`,
# three of the four wrong-lock cases (each guard alone, the guards off),
# the brute-force rectangle check and two of
# the three calibration cases (the accuracy one stays). All run natively in
# make test and under qemu in the full make test-arm64.
ARM_CI_LABELS ?= ^(test_vision|test_planar|test_daemon)$$
ARM_CI_EXCLUDE ?= ^(CalibrationDriftGate|DaemonCalibrationRefine|DaemonBrokenFrameStatus|Effects/EffectGates|EffectGates|PlanarEnvelope|Widths/ThinFrame|LoopDiscipline|ControlSocket|DaemonClosedLoop|DaemonSurface[A-Za-z]*|DaemonLiveCalibration)\.|^DaemonTest\.AClientThatNeverReads|^LargestInscribedRectangle\.RandomConvex|^ProCamCalibration\.(DetectsCard|OnePose)|^WrongLock\.(The|Without)
test-arm64-ci: ARM_CTEST_FLAGS = -L '$(ARM_CI_LABELS)' -E '$(ARM_CI_EXCLUDE)'
test-arm64-ci: test-arm64

# Debian packages (debian/, scripts/build-deb): keystoned and keystone-tools,
# built with dpkg-buildpackage and checked by lintian; every architecture's
# .deb, .ddeb, .buildinfo and .changes land in DEB_DIR. The ARM packages are
# cross-built against the sysroots of test-arm64/test-armhf. test-deb
# installs the amd64 packages in a clean Debian 12 chroot (tests/pkg).
DEB_DIR ?= build-deb

.PHONY: deb deb-arm64 deb-armhf test-deb

deb: deps
	JOBS=$(JOBS) ./scripts/build-deb $(DEB_DIR)

deb-arm64 deb-armhf: deb-%: deps
	./scripts/make-sysroot $* $(SYSROOT_DIR)/$*
	JOBS=$(JOBS) ./scripts/build-deb $(DEB_DIR) $* $(SYSROOT_DIR)/$*

test-deb: deb
	./tests/pkg/install-test $(DEB_DIR)
