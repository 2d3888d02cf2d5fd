#!/bin/sh
# `keystone-tool calibrate-procam` on recorded sessions of both methods, as
# `keystone-tool compare-procam --record` writes them from the simulated
# rig (three poses, 320x240): each solved by its own method, --method
# checked against the recording, bad recordings refused with the file and
# the reason, the output file written only on success. Exit 0 pass, 1 fail.
#
# usage: sh tests/cli/calibrate_procam.sh BUILD_DIR/bin
set -u

BIN=${1:?usage: calibrate_procam.sh BUILD_DIR/bin}
TOOL="$BIN/keystone-tool"
[ -x "$TOOL" ] || { echo "FAIL: no executable $TOOL"; exit 1; }

TMP=$(mktemp -d) || exit 1
trap 'rm -rf "$TMP"' EXIT INT TERM

fail() { echo "FAIL: $*"; [ -s "$TMP/err" ] && sed 's/^/  stderr: /' "$TMP/err"; exit 1; }

"$TOOL" compare-procam --camera 320x240 --poses 3 --board 7x5 --square 0.055 --record "$TMP/rec" --json \
  > "$TMP/out" 2> "$TMP/err" || fail "compare-procam exit status $?"
grep -q '"method":"crosses"' "$TMP/out" || fail "no crosses run: $(cat "$TMP/out")"
grep -q '"method":"graycode"' "$TMP/out" || fail "no graycode run: $(cat "$TMP/out")"
G="$TMP/rec/graycode"
[ -s "$G/procam.yml" ] || fail "no $G/procam.yml"
grep -q '^method: graycode' "$G/procam.yml" || fail "procam.yml: $(cat "$G/procam.yml")"
[ -s "$G/pose_02_35.png" ] || fail "no last frame of pose 2: $(ls "$G")"

# Each method on its own recording.
"$TOOL" calibrate-procam --captures "$G" --out "$TMP/g.yml" --method graycode --json > "$TMP/out" 2> "$TMP/err" \
  || fail "graycode: exit status $?"
grep -q '"method":"graycode"' "$TMP/out" || fail "graycode: $(cat "$TMP/out")"
grep -q '"poses":3' "$TMP/out" || fail "graycode: not 3 poses: $(cat "$TMP/out")"
MEAN=$(sed -n 's/.*"held_out_mean_px":\([0-9.e+-]*\).*/\1/p' "$TMP/out")
awk -v m="$MEAN" 'BEGIN { exit !(m > 0 && m < 0.5) }' || fail "graycode: held-out mean $MEAN px: $(cat "$TMP/out")"
grep -q '^projector_matrix: !!opencv-matrix' "$TMP/g.yml" || fail "g.yml: $(cat "$TMP/g.yml")"
grep -q '^R: !!opencv-matrix' "$TMP/g.yml" || fail "g.yml has no R: $(cat "$TMP/g.yml")"
"$TOOL" calibrate-procam --captures "$G" --out "$TMP/g2.yml" > "$TMP/out" 2> "$TMP/err" \
  || fail "graycode without --method: exit status $?"
grep -q "calibrated from 3 poses (.* Gray code)" "$TMP/out" || fail "text report: $(cat "$TMP/out")"
"$TOOL" calibrate-procam --captures "$TMP/rec/crosses" --out "$TMP/c.yml" --method crosses --json \
  > "$TMP/out" 2> "$TMP/err" || fail "crosses: exit status $?"
grep -q '"method":"crosses"' "$TMP/out" || fail "crosses: $(cat "$TMP/out")"

expect_error() {
  what=$1; pattern=$2; shift 2
  if "$TOOL" calibrate-procam "$@" --out "$TMP/bad.yml" > "$TMP/out" 2> "$TMP/err"; then fail "$what: exit 0"; fi
  grep -q -- "$pattern" "$TMP/err" || fail "$what: message does not mention '$pattern'"
  [ -e "$TMP/bad.yml" ] && fail "$what: an output file was written"
  return 0
}
expect_error "the other method" "a graycode session, not crosses" --captures "$G" --method crosses
expect_error "an unknown method" "--method must be crosses or graycode" --captures "$G" --method phase
cp -r "$G" "$TMP/broken"
sed -i 's/^code_period_px: .*/code_period_px: 15/' "$TMP/broken/procam.yml"
expect_error "an odd period" "code_period_px" --captures "$TMP/broken"
cp "$G/procam.yml" "$TMP/broken/procam.yml"
sed -i '/^board_square:/d' "$TMP/broken/procam.yml"
expect_error "no board_square" "board_square" --captures "$TMP/broken"
cp "$G/procam.yml" "$TMP/broken/procam.yml"
sed -i 's/^method: .*/method: dots/' "$TMP/broken/procam.yml"
expect_error "an unknown recorded method" "'dots' is not graycode or crosses" --captures "$TMP/broken"
cp "$G/procam.yml" "$TMP/broken/procam.yml"
rm "$TMP/broken/pose_01_20.png"
expect_error "a missing frame" "pose_01_20.png: missing" --captures "$TMP/broken"
echo "PASS"
