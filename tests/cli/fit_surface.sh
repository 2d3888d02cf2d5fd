#!/bin/sh
# The `keystone-tool fit-surface` contract (CONVENTIONS.md, "Binaries"),
# with POSIX tools only: exit 0 pass, 1 fail.
#
# usage: sh tests/cli/fit_surface.sh BUILD_DIR/bin
set -u

BIN=${1:?usage: fit_surface.sh BUILD_DIR/bin}
TOOL="$BIN/keystone-tool"
[ -x "$TOOL" ] || { echo "FAIL: no executable $TOOL"; exit 1; }

TMP=$(mktemp -d) || exit 1
trap 'rm -rf "$TMP"' EXIT INT TERM

fail() { echo "FAIL: $*"; [ -s "$TMP/err" ] && sed 's/^/  stderr: /' "$TMP/err"; exit 1; }

# The capture: a 640x480 grey image of a 9x7 board of 40 px squares from
# (120, 100), so its 8x6 inner corners lie at (159.5 + 40 i, 139.5 + 40 j).
awk 'BEGIN { w = 640; h = 480; print "P2"; print w, h; print 255;
  for (y = 0; y < h; y++) for (x = 0; x < w; x++) {
    i = int((x - 120) / 40); j = int((y - 100) / 40);
    v = 200;
    if (x >= 120 && y >= 100 && i < 9 && j < 7) v = ((i + j) % 2 == 0) ? 30 : 220;
    print v } }' > "$TMP/capture.pgm"
# The same corners in the 854x480 projector: (99.5 + 90 i, 59.5 + 70 j).
awk 'BEGIN { printf "["; for (j = 0; j < 6; j++) for (i = 0; i < 8; i++)
  printf "%s[%.1f, %.1f]", (i + j ? ", " : ""), 99.5 + 90 * i, 59.5 + 70 * j; print "]" }' > "$TMP/corners.json"

run() { "$TOOL" fit-surface --capture "$TMP/capture.pgm" --inner 8x6 --proj-corners "$TMP/corners.json" \
  --projector 854x480 --content 1280x720 "$@"; }

run --out "$TMP/map.yml" --draw "$TMP/drawn.png" > "$TMP/out" 2> "$TMP/err" || fail "exit status $? on a good capture"
[ -s "$TMP/drawn.png" ] || fail "--draw wrote nothing"
for key in map_x map_y target_rect; do
  grep -q "^$key:" "$TMP/map.yml" || fail "no $key in MAP.yml"
done
# map_x and map_y: CV_32F ("f"), projector size.
[ "$(grep -A3 '^map_x:' "$TMP/map.yml" | tr -d ' ' | tr '\n' ' ')" = "map_x:!!opencv-matrix rows:480 cols:854 dt:f " ] \
  || fail "map_x header: $(grep -A3 '^map_x:' "$TMP/map.yml" | tr '\n' ' ')"
grep -A3 '^map_y:' "$TMP/map.yml" | grep -q 'dt: f' || fail "map_y is not CV_32F"
# target_rect: the largest 16:9 rectangle inside the corner grid
# (159.5..439.5 x 139.5..339.5): 280 x 157.5 camera px.
sed -n 's/.*"target_rect": *\[\([^]]*\)\].*/\1/p' "$TMP/out" | awk -F', *' '
  { if (NF != 4) { print "target_rect has " NF " numbers"; exit 1 }
    if ($1 < 159 || $1 + $3 > 440 || $2 < 139 || $2 + $4 > 340) { print "outside the grid: " $0; exit 1 }
    if ($3 < 277) { print "narrower than the grid allows: " $3; exit 1 }
    a = $3 / $4 / (16 / 9); if (a < 0.995 || a > 1.005) { print "aspect off: " $3 / $4; exit 1 } }
  END { if (NR != 1) { print "no target_rect"; exit 1 } }' \
  || fail "target_rect in $(cat "$TMP/out")"
grep -q '"rms_camera_px": *[0-9.e-]*' "$TMP/out" || fail "no rms_camera_px in $(cat "$TMP/out")"
grep -q '"ms": *[0-9.]*' "$TMP/out" || fail "no ms in $(cat "$TMP/out")"

# Without --extend nothing is said of an extension (the contract's output).
grep -q 'extended_px' "$TMP/out" && fail "extended_px without --extend: $(cat "$TMP/out")"
# --extend: the board is flat and seen square-on, so the fit without the
# outer ring predicts it exactly and the map reaches one square beyond the
# grid (60 projector px: the margin above and below, 34 camera px there):
# target_rect grows past the corners (333 x 187 against 279 x 157), within
# one square of them, still 16:9.
run --out "$TMP/map_ext.yml" --extend > "$TMP/out" 2> "$TMP/err" || fail "exit status $? with --extend"
sed -n 's/.*"extended_px": *\([0-9.e+-]*\).*/\1/p' "$TMP/out" | awk '{ if ($1 < 59 || $1 > 61) { print "extended_px " $1; exit 1 } }
  END { if (NR != 1) { print "no extended_px"; exit 1 } }' || fail "--extend: $(cat "$TMP/out")"
grep -q '"ring_rms_camera_px": *[0-9.e-]*' "$TMP/out" || fail "no ring_rms_camera_px in $(cat "$TMP/out")"
grep -q 'not_extended' "$TMP/out" && fail "--extend refused on a flat board: $(cat "$TMP/out")"
sed -n 's/.*"target_rect": *\[\([^]]*\)\].*/\1/p' "$TMP/out" | awk -F', *' '
  { if ($1 < 119 || $1 + $3 > 480 || $2 < 99 || $2 + $4 > 380) { print "beyond one square: " $0; exit 1 }
    if ($3 < 320) { print "not wider than the grid: " $3; exit 1 }
    a = $3 / $4 / (16 / 9); if (a < 0.995 || a > 1.005) { print "aspect off: " $3 / $4; exit 1 } }
  END { if (NR != 1) { print "no target_rect"; exit 1 } }' \
  || fail "--extend target_rect in $(cat "$TMP/out")"
for key in map_x map_y target_rect; do
  grep -q "^$key:" "$TMP/map_ext.yml" || fail "no $key in the extended MAP.yml"
done

# Bad input: a clear error, non-zero exit, and the map written before kept.
cp "$TMP/map.yml" "$TMP/map.before"
expect_error() {
  what=$1; pattern=$2; shift 2
  if "$@" > "$TMP/out" 2> "$TMP/err"; then fail "$what: exit 0"; fi
  grep -q -- "$pattern" "$TMP/err" || fail "$what: message does not mention '$pattern'"
  cmp -s "$TMP/map.yml" "$TMP/map.before" || fail "$what: MAP.yml changed"
}
awk 'BEGIN { print "P2"; print 640, 480; print 255; for (k = 0; k < 640 * 480; k++) print 128 }' > "$TMP/blank.pgm"
expect_error "board not found" "not found" "$TOOL" fit-surface --capture "$TMP/blank.pgm" --inner 8x6 \
  --proj-corners "$TMP/corners.json" --projector 854x480 --content 1280x720 --out "$TMP/map.yml"
awk 'BEGIN { print "[[1, 2], [3, 4]]" }' > "$TMP/few.json"
expect_error "too few corners" "few.json" "$TOOL" fit-surface --capture "$TMP/capture.pgm" --inner 8x6 \
  --proj-corners "$TMP/few.json" --projector 854x480 --content 1280x720 --out "$TMP/map.yml"
echo "not json" > "$TMP/bad.json"
expect_error "corners not JSON" "bad.json" "$TOOL" fit-surface --capture "$TMP/capture.pgm" --inner 8x6 \
  --proj-corners "$TMP/bad.json" --projector 854x480 --content 1280x720 --out "$TMP/map.yml"
expect_error "missing capture" "none.png" "$TOOL" fit-surface --capture "$TMP/none.png" --inner 8x6 \
  --proj-corners "$TMP/corners.json" --projector 854x480 --content 1280x720 --out "$TMP/map.yml"
expect_error "bad --content" "--content" run --content 16by9 --out "$TMP/map.yml"
expect_error "no --out" "--out" run
echo "PASS"
