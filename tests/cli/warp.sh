#!/bin/sh
# The `keystone-tool warp` contract (CONVENTIONS.md, "Binaries"), with POSIX
# tools only (sh, awk, od, tail, cmp, grep): exit 0 pass, 1 fail, 77 when
# everything but the GL renderer passed and this machine has no EGL (unless
# KEYSTONE_REQUIRE_EGL=1, which makes that a failure).
#
# usage: sh tests/cli/warp.sh BUILD_DIR/bin
set -u

BIN=${1:?usage: warp.sh BUILD_DIR/bin}
TOOL="$BIN/keystone-tool"
[ -x "$TOOL" ] || { echo "FAIL: no executable $TOOL"; exit 1; }

TMP=$(mktemp -d) || exit 1
trap 'rm -rf "$TMP"' EXIT INT TERM

fail() { echo "FAIL: $*"; [ -s "$TMP/err" ] && sed 's/^/  stderr: /' "$TMP/err"; exit 1; }

# A 96x64 colour test image as ASCII PPM (OpenCV reads it like any image).
awk 'BEGIN { w = 96; h = 64; print "P3"; print w, h; print 255;
  for (y = 0; y < h; y++) for (x = 0; x < w; x++)
    print int(127 + 100 * sin(x * 0.3)), int(127 + 100 * cos(y * 0.25)), (x * 2 + y * 3) % 256 }' > "$TMP/in.ppm"

# A 60x40 map (OpenCV FileStorage YAML): a 1.5x zoom, the first column
# showing nothing; target_rect must be ignored.
awk 'BEGIN { w = 60; h = 40;
  print "%YAML:1.0"; print "---";
  for (k = 0; k < 2; k++) {
    print (k == 0 ? "map_x" : "map_y") ": !!opencv-matrix";
    print "   rows: " h; print "   cols: " w; print "   dt: f"; printf "   data: [ ";
    for (y = 0; y < h; y++) for (x = 0; x < w; x++) {
      v = (x == 0) ? -1 : (k == 0 ? x * 1.5 + 2.25 : y * 1.5 + 1.75);
      printf "%s%s", v, (y == h - 1 && x == w - 1) ? " ]\n" : ", ";
    }
  }
  print "target_rect: !!opencv-matrix"; print "   rows: 1"; print "   cols: 4"; print "   dt: d";
  print "   data: [ 10., 20., 30., 40. ]" }' > "$TMP/map.yml"

H="1.1,0.08,-3.5,-0.05,1.02,2.25,0.0009,0.0004,1"
IDENTITY="1,0,0,0,1,0,0,0,1"

# Bytes 16..23 of a PNG are the IHDR width and height, big-endian.
png_size() {
    od -An -v -tu1 -j16 -N8 "$1" | awk '{ printf "%dx%d", (($1*256+$2)*256+$3)*256+$4, (($5*256+$6)*256+$7)*256+$8 }'
}
is_png() { [ "$(od -An -tx1 -N8 "$1" | tr -d ' \n')" = "89504e470d0a1a0a" ]; }

# PSNR (dB) between two binary PPMs of W x H (imwrite .ppm writes P6).
ppm_psnr() {
    n=$(($3 * $4 * 3))
    tail -c "$n" "$1" | od -An -v -tu1 | tr -s ' ' '\n' | grep -v '^$' > "$TMP/a.txt"
    tail -c "$n" "$2" | od -An -v -tu1 | tr -s ' ' '\n' | grep -v '^$' > "$TMP/b.txt"
    paste "$TMP/a.txt" "$TMP/b.txt" | awk -v n="$n" '{ d = $1 - $2; s += d * d; c++ }
        END { if (c != n) { print "size-mismatch"; exit }
              if (s == 0) print 999; else printf "%.1f", 10 * log(255 * 255 * c / s) / log(10) }'
}

expect_ok() {  # description, then the warp arguments
    what=$1; shift
    "$TOOL" warp "$@" > "$TMP/out" 2> "$TMP/err" || fail "$what: exit status $?"
}

expect_usage_error() {  # description, then the warp arguments
    what=$1; shift
    "$TOOL" warp "$@" > "$TMP/out" 2> "$TMP/err"
    rc=$?
    [ "$rc" -eq 1 ] || fail "$what: expected exit 1, got $rc"
    [ -s "$TMP/err" ] || fail "$what: no error message"
}

# --- CPU renderer ---------------------------------------------------------
expect_ok "cpu homography" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --renderer cpu --out "$TMP/cpu.png"
is_png "$TMP/cpu.png" || fail "cpu homography: output is not a PNG"
[ "$(png_size "$TMP/cpu.png")" = "120x80" ] || fail "cpu homography: output is $(png_size "$TMP/cpu.png"), not 120x80"
expect_ok "cpu map" --in "$TMP/in.ppm" --map "$TMP/map.yml" --renderer cpu --out "$TMP/cpu_map.png"
[ "$(png_size "$TMP/cpu_map.png")" = "60x40" ] || fail "cpu map: output is not 60x40"
expect_ok "cpu bench" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --renderer cpu --bench 5 --json
grep -Eq '^\{"ms_per_frame": [0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?\}$' "$TMP/out" ||
    fail "cpu bench: output is not {\"ms_per_frame\": number}: $(cat "$TMP/out")"

# --- Bad arguments: exit 1 with a message ---------------------------------
expect_usage_error "no --in" --homography "$H" --size 120x80 --out "$TMP/x.png"
expect_usage_error "8 numbers" --in "$TMP/in.ppm" --homography "1,0,0,0,1,0,0,0" --size 120x80 --out "$TMP/x.png"
expect_usage_error "non-number" --in "$TMP/in.ppm" --homography "1,0,0,0,1,0,0,0,z" --size 120x80 --out "$TMP/x.png"
expect_usage_error "bad size" --in "$TMP/in.ppm" --homography "$H" --size 120by80 --out "$TMP/x.png"
expect_usage_error "no size" --in "$TMP/in.ppm" --homography "$H" --out "$TMP/x.png"
expect_usage_error "both warps" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --map "$TMP/map.yml" --out "$TMP/x.png"
expect_usage_error "no warp" --in "$TMP/in.ppm" --out "$TMP/x.png"
expect_usage_error "bad renderer" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --renderer vulkan --out "$TMP/x.png"
expect_usage_error "missing input" --in "$TMP/nope.png" --homography "$H" --size 120x80 --renderer cpu --out "$TMP/x.png"
expect_usage_error "missing map" --in "$TMP/in.ppm" --map "$TMP/nope.yml" --renderer cpu --out "$TMP/x.png"
expect_usage_error "unknown flag" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --frobnicate --out "$TMP/x.png"
expect_usage_error "bad bench" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --renderer cpu --bench 0 --json
expect_usage_error "no out" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --renderer cpu
[ -e "$TMP/x.png" ] && fail "a failed run wrote its output"

# --- GL renderer (the default) --------------------------------------------
if ! "$TOOL" warp --in "$TMP/in.ppm" --homography "$H" --size 120x80 --out "$TMP/gl.png" > "$TMP/out" 2> "$TMP/err"; then
    if grep -q "EGL unavailable" "$TMP/err" && [ "${KEYSTONE_REQUIRE_EGL:-0}" != 1 ]; then
        echo "SKIP: the GL renderer needs EGL: $(cat "$TMP/err")"
        exit 77
    fi
    fail "gl homography"
fi
is_png "$TMP/gl.png" || fail "gl homography: output is not a PNG"
[ "$(png_size "$TMP/gl.png")" = "120x80" ] || fail "gl homography: output is not 120x80"

# GL against CPU, pixel by pixel, through binary PPM outputs.
expect_ok "gl homography ppm" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --renderer gl --out "$TMP/gl.ppm"
expect_ok "cpu homography ppm" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --renderer cpu --out "$TMP/cpu.ppm"
p=$(ppm_psnr "$TMP/gl.ppm" "$TMP/cpu.ppm" 120 80)
echo "gl vs cpu homography: PSNR $p dB"
awk -v p="$p" 'BEGIN { exit !(p + 0 >= 38) }' || fail "gl vs cpu homography: PSNR $p dB < 38"

expect_ok "gl map ppm" --in "$TMP/in.ppm" --map "$TMP/map.yml" --renderer gl --out "$TMP/gl_map.ppm"
expect_ok "cpu map ppm" --in "$TMP/in.ppm" --map "$TMP/map.yml" --renderer cpu --out "$TMP/cpu_map.ppm"
p=$(ppm_psnr "$TMP/gl_map.ppm" "$TMP/cpu_map.ppm" 60 40)
echo "gl vs cpu map: PSNR $p dB"
awk -v p="$p" 'BEGIN { exit !(p + 0 >= 38) }' || fail "gl vs cpu map: PSNR $p dB < 38"

# The identity is exact in both.
expect_ok "gl identity" --in "$TMP/in.ppm" --homography "$IDENTITY" --size 96x64 --renderer gl --out "$TMP/gl_id.ppm"
expect_ok "cpu identity" --in "$TMP/in.ppm" --homography "$IDENTITY" --size 96x64 --renderer cpu --out "$TMP/cpu_id.ppm"
cmp -s "$TMP/gl_id.ppm" "$TMP/cpu_id.ppm" || fail "identity warp: gl and cpu differ"

expect_ok "gl bench" --in "$TMP/in.ppm" --homography "$H" --size 120x80 --bench 5 --json
grep -Eq '^\{"ms_per_frame": [0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?\}$' "$TMP/out" ||
    fail "gl bench: output is not {\"ms_per_frame\": number}: $(cat "$TMP/out")"

echo "PASS"
exit 0
