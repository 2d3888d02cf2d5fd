#!/bin/sh
# The `keystone-tool detect-checkerboard` contract (CONVENTIONS.md,
# "Binaries"), with POSIX tools only: exit 0 pass, 1 fail.
#
# usage: sh tests/cli/detect_checkerboard.sh BUILD_DIR/bin
set -u

BIN=${1:?usage: detect_checkerboard.sh BUILD_DIR/bin}
TOOL="$BIN/keystone-tool"
[ -x "$TOOL" ] || { echo "FAIL: no executable $TOOL"; exit 1; }

TMP=$(mktemp -d) || exit 1
trap 'rm -rf "$TMP"' EXIT INT TERM

fail() { echo "FAIL: $*"; [ -s "$TMP/err" ] && sed 's/^/  stderr: /' "$TMP/err"; exit 1; }

# A 400x300 grey board as ASCII PGM: 9x7 squares of 30 px from (40, 40),
# black first, on white; its 8x6 inner corners lie at x = 40 + 30 (i + 1) - 0.5.
awk 'BEGIN { w = 400; h = 300; print "P2"; print w, h; print 255;
  for (y = 0; y < h; y++) for (x = 0; x < w; x++) {
    i = int((x - 40) / 30); j = int((y - 40) / 30);
    v = 230;
    if (x >= 40 && y >= 40 && i < 9 && j < 7) v = ((i + j) % 2 == 0) ? 25 : 230;
    print v } }' > "$TMP/board.pgm"

# Found: 48 corners, row-major from the top-left, within 0.1 px.
"$TOOL" detect-checkerboard "$TMP/board.pgm" --inner 8x6 --json > "$TMP/out" 2> "$TMP/err" || fail "exit status $? on a good board"
sed 's/.*"corners": \[\[//; s/\]\], "ms".*//; s/\], \[/\n/g' "$TMP/out" | awk -F', ' '
  { x[NR - 1] = $1; y[NR - 1] = $2 }
  END { if (NR != 48) { print NR " corners"; exit 1 }
    for (q = 0; q < 48; q++) {
      ex = 40 + 30 * (q % 8 + 1) - 0.5; ey = 40 + 30 * (int(q / 8) + 1) - 0.5;
      if ((x[q] - ex) ^ 2 + (y[q] - ey) ^ 2 > 0.01) { print "corner " q " at " x[q] "," y[q] ", expected " ex "," ey; exit 1 } } }' \
  || fail "corners: $(cat "$TMP/out" | cut -c1-200)"
grep -q '"found": true' "$TMP/out" || fail "no \"found\": true in $(cut -c1-200 "$TMP/out")"
grep -q '"ms": [0-9.]*}' "$TMP/out" || fail "no \"ms\" in $(cut -c1-200 "$TMP/out")"

# Not found: a clear false with a reason, exit 0, no corners.
"$TOOL" detect-checkerboard "$TMP/board.pgm" --inner 9x6 --json > "$TMP/out" 2> "$TMP/err" || fail "exit status $? on a wrong --inner"
grep -q '"found": false, "corners": \[\]' "$TMP/out" || fail "wrong --inner: $(cat "$TMP/out")"
grep -q '"reason": "' "$TMP/out" || fail "no reason: $(cat "$TMP/out")"

# --draw writes a picture.
"$TOOL" detect-checkerboard "$TMP/board.pgm" --inner 8x6 --draw "$TMP/drawn.png" > "$TMP/out" 2> "$TMP/err" || fail "--draw exit status $?"
[ -s "$TMP/drawn.png" ] || fail "--draw wrote nothing"
grep -q "found 8x6" "$TMP/out" || fail "text output: $(cat "$TMP/out")"

# Bad input: a clear error naming what is wrong, non-zero exit.
expect_error() {
  what=$1; pattern=$2; shift 2
  if "$TOOL" detect-checkerboard "$@" > "$TMP/out" 2> "$TMP/err"; then fail "$what: exit 0"; fi
  grep -q -- "$pattern" "$TMP/err" || fail "$what: message does not mention '$pattern'"
}
expect_error "missing image" "$TMP/none.png" "$TMP/none.png" --inner 8x6
echo "not an image" > "$TMP/bad.png"
expect_error "unreadable image" "$TMP/bad.png" "$TMP/bad.png" --inner 8x6
expect_error "bad --inner" "--inner" "$TMP/board.pgm" --inner 8by6
expect_error "too small --inner" "--inner" "$TMP/board.pgm" --inner 1x6
expect_error "no --inner" "--inner" "$TMP/board.pgm"
expect_error "no image" "IMAGE" --inner 8x6
expect_error "unknown option" "--frobnicate" "$TMP/board.pgm" --inner 8x6 --frobnicate

# A real photograph, where Debian's opencv-doc package puts them.
PHOTO=/usr/share/doc/opencv-doc/examples/data/left01.jpg
if [ -r "$PHOTO" ]; then
  "$TOOL" detect-checkerboard "$PHOTO" --inner 9x6 --json > "$TMP/out" 2> "$TMP/err" || fail "photo exit status $?"
  grep -q '"found": true' "$TMP/out" || fail "left01.jpg not found: $(cut -c1-300 "$TMP/out")"
fi
echo "PASS"
