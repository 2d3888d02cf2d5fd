#!/bin/sh
# The `keystone-tool calibrate-camera` contract (CONVENTIONS.md, "Binaries"),
# with POSIX tools only: exit 0 pass, 1 fail, 77 when OpenCV's sample
# photographs (Debian's opencv-doc) are absent, after the checks that need
# none.
#
# usage: sh tests/cli/calibrate_camera.sh BUILD_DIR/bin
set -u

BIN=${1:?usage: calibrate_camera.sh BUILD_DIR/bin}
TOOL="$BIN/keystone-tool"
[ -x "$TOOL" ] || { echo "FAIL: no executable $TOOL"; exit 1; }

TMP=$(mktemp -d) || exit 1
trap 'rm -rf "$TMP"' EXIT INT TERM

fail() { echo "FAIL: $*"; [ -s "$TMP/err" ] && sed 's/^/  stderr: /' "$TMP/err"; exit 1; }

# A 400x300 frontal board as ASCII PGM (8x6 inner corners) and a blank image.
awk 'BEGIN { w = 400; h = 300; print "P2"; print w, h; print 255;
  for (y = 0; y < h; y++) for (x = 0; x < w; x++) {
    i = int((x - 40) / 30); j = int((y - 40) / 30);
    v = 230;
    if (x >= 40 && y >= 40 && i < 9 && j < 7) v = ((i + j) % 2 == 0) ? 25 : 230;
    print v } }' > "$TMP/board.pgm"
awk 'BEGIN { print "P2"; print 400, 300; print 255; for (k = 0; k < 400 * 300; k++) print 128 }' > "$TMP/blank.pgm"

# A calibration file with keys of its own that every run must keep.
cat > "$TMP/existing.yml" <<'EOF'
%YAML:1.0
---
camera_width: 1
projector_width: 1024
projector_height: 768
projector_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1500., 0., 512., 0., 1500., 384., 0., 0., 1. ]
note: "kept as it is"
EOF
cp "$TMP/existing.yml" "$TMP/cal.yml"

# Bad input: a clear error naming what is wrong, non-zero exit, the
# calibration file untouched.
expect_error() {
  what=$1; pattern=$2; shift 2
  if "$TOOL" calibrate-camera "$@" > "$TMP/out" 2> "$TMP/err"; then fail "$what: exit 0"; fi
  grep -q -- "$pattern" "$TMP/err" || fail "$what: message does not mention '$pattern'"
  cmp -s "$TMP/existing.yml" "$TMP/cal.yml" || fail "$what: the calibration file was changed"
}
B="$TMP/board.pgm"
expect_error "missing image" "$TMP/none.png" "$B" "$TMP/none.png" "$B" --inner 8x6 --square 0.03 --out "$TMP/cal.yml"
echo "not an image" > "$TMP/bad.png"
expect_error "unreadable image" "$TMP/bad.png" "$B" "$TMP/bad.png" --inner 8x6 --square 0.03 --out "$TMP/cal.yml"
expect_error "bad --inner" "--inner" "$B" --inner 8by6 --square 0.03 --out "$TMP/cal.yml"
expect_error "too small --inner" "--inner" "$B" --inner 1x6 --square 0.03 --out "$TMP/cal.yml"
expect_error "no --inner" "--inner" "$B" --square 0.03 --out "$TMP/cal.yml"
expect_error "zero --square" "--square" "$B" --inner 8x6 --square 0 --out "$TMP/cal.yml"
expect_error "negative --square" "--square" "$B" --inner 8x6 --square -0.03 --out "$TMP/cal.yml"
expect_error "non-numeric --square" "--square" "$B" --inner 8x6 --square 3cm --out "$TMP/cal.yml"
expect_error "no --square" "--square" "$B" --inner 8x6 --out "$TMP/cal.yml"
expect_error "no --out" "--out" "$B" --inner 8x6 --square 0.03
expect_error "no image" "IMAGE" --inner 8x6 --square 0.03 --out "$TMP/cal.yml"
expect_error "unknown option" "--frobnicate" "$B" --inner 8x6 --square 0.03 --out "$TMP/cal.yml" --frobnicate
expect_error "fewer than 3 usable images" "at least 3" "$B" "$B" "$TMP/blank.pgm" --inner 8x6 --square 0.03 \
  --out "$TMP/cal.yml"
grep -q "blank.pgm: no 8x6 board found" "$TMP/err" || fail "the image without a board is not named"

DATA=/usr/share/doc/opencv-doc/examples/data
if [ ! -r "$DATA/left01.jpg" ]; then
  echo "SKIP: OpenCV's sample photographs ($DATA, Debian's opencv-doc) are absent"
  exit 77
fi

# An image whose board the others' lens does not explain: left12.jpg shrunk
# about the centre, so that the curvature of the edge of the view sits in
# its middle.
"$TOOL" warp --in "$DATA/left12.jpg" --homography 0.6,0,128,0,0.6,96,0,0,1 --size 640x480 --renderer cpu \
  --out "$TMP/shrunk.png" > "$TMP/out" 2> "$TMP/err" || fail "warp exit status $?"

PHOTOS=$(ls "$DATA"/left[0-9][0-9].jpg)
# shellcheck disable=SC2086
expect_error "images of two sizes" "blank.pgm' is 400x300" $PHOTOS "$TMP/blank.pgm" --inner 9x6 --square 0.025 \
  --out "$TMP/cal.yml"
awk 'BEGIN { print "P2"; print 640, 480; print 255; for (k = 0; k < 640 * 480; k++) print 128 }' > "$TMP/blank.pgm"
# shellcheck disable=SC2086
"$TOOL" calibrate-camera $PHOTOS "$TMP/blank.pgm" "$TMP/shrunk.png" --inner 9x6 --square 0.025 \
  --out "$TMP/cal.yml" --json > "$TMP/out" 2> "$TMP/err" || fail "exit status $? on the sample photographs"
N=$(echo "$PHOTOS" | wc -l)

J=$(cat "$TMP/out")
numbers() { echo "$J" | sed -n "s/.*\"$1\": \[\([^]]*\)\].*/\1/p" | awk -F', ' '{ print NF }'; }
[ "$(numbers camera_matrix)" = 9 ] || fail "camera_matrix is not 9 numbers: $J"
[ "$(numbers camera_distortion)" = 5 ] || fail "camera_distortion is not 5 numbers: $J"
echo "$J" | grep -q "\"images_used\": $N," || fail "images_used is not $N: $J"
echo "$J" | grep -q "\"images_rejected\": \[\"$TMP/blank.pgm\", \"$TMP/shrunk.png\"\]}" \
  || fail "images_rejected is not the blank and the shrunk image: $J"
RMS=$(echo "$J" | sed -n 's/.*"rms_px": \([0-9.e+-]*\),.*/\1/p')
awk -v r="$RMS" 'BEGIN { exit !(r > 0.05 && r < 0.3) }' || fail "rms_px $RMS outside 0.05-0.3 px: $J"
FX=$(echo "$J" | sed -n 's/.*"camera_matrix": \[\([0-9.e+-]*\),.*/\1/p')
awk -v f="$FX" 'BEGIN { exit !(f > 525 && f < 545) }' || fail "fx $FX is not about 533 px: $J"
grep -q "shrunk.png: dropped, reprojection RMS" "$TMP/err" || fail "no message for the dropped image"
grep -q "blank.pgm: no 9x6 board found" "$TMP/err" || fail "no message for the image without a board"

# The file: the camera keys written, the other keys kept.
C="$TMP/cal.yml"
grep -q '^camera_width: 640$' "$C" || fail "camera_width: $(cat "$C")"
grep -q '^camera_height: 480$' "$C" || fail "camera_height: $(cat "$C")"
grep -q '^camera_matrix: !!opencv-matrix' "$C" || fail "camera_matrix: $(cat "$C")"
grep -q '^camera_distortion: !!opencv-matrix' "$C" || fail "camera_distortion: $(cat "$C")"
grep -q '^projector_width: 1024$' "$C" || fail "projector_width lost: $(cat "$C")"
grep -q '^projector_height: 768$' "$C" || fail "projector_height lost: $(cat "$C")"
grep -q '^projector_matrix: !!opencv-matrix' "$C" || fail "projector_matrix lost: $(cat "$C")"
grep -q '1500\., 0\., 512\.' "$C" || fail "projector_matrix changed: $(cat "$C")"
grep -q '^note: "*kept as it is"*$' "$C" || fail "note lost: $(cat "$C")"
[ "$(grep -c '^camera_width:' "$C")" = 1 ] || fail "camera_width twice: $(cat "$C")"
ls "$TMP" | grep -q 'cal.yml.tmp' && fail "a temporary file was left behind"

# A new file; and the text report without --json.
"$TOOL" calibrate-camera $PHOTOS --inner 9x6 --square 0.025 --out "$TMP/new.yml" > "$TMP/out" 2> "$TMP/err" \
  || fail "exit status $? writing a new file"
grep -q "calibrated from $N of $N images" "$TMP/out" || fail "text report: $(cat "$TMP/out")"
grep -q '^camera_matrix: !!opencv-matrix' "$TMP/new.yml" || fail "new file: $(cat "$TMP/new.yml")"

# A calibration file that is not YAML is reported and left as it is.
printf 'projector_width: [\n' > "$TMP/broken.yml"
cp "$TMP/broken.yml" "$TMP/broken.orig"
if "$TOOL" calibrate-camera $PHOTOS --inner 9x6 --square 0.025 --out "$TMP/broken.yml" > "$TMP/out" 2> "$TMP/err"; then
  fail "a broken calibration file: exit 0"
fi
grep -q "$TMP/broken.yml" "$TMP/err" || fail "the broken calibration file is not named"
cmp -s "$TMP/broken.yml" "$TMP/broken.orig" || fail "the broken calibration file was changed"
echo "PASS"
