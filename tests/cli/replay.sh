#!/bin/sh
# keystoned --replay against the contract of CONVENTIONS.md: one trace line
# per frame with the documented keys, exit 0; a bad scene directory gets a
# message naming what is wrong and a non-zero exit.
set -eu
bin=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$bin/keystone-tool" sim --scenario sweep --out "$tmp/scene" --frames 24 --size 320x240 >/dev/null
"$bin/keystoned" --replay "$tmp/scene" --trace "$tmp/trace.jsonl" || fail "replay exited $?"
lines=$(wc -l <"$tmp/trace.jsonl")
[ "$lines" -eq 24 ] || fail "expected 24 trace lines, got $lines"
first=$(head -n 1 "$tmp/trace.jsonl")
last=$(tail -n 1 "$tmp/trace.jsonl")
echo "$first" | grep -q '"frame":0' || fail "first line is not frame 0: $first"
echo "$last" | grep -q '"frame":23' || fail "last line is not frame 23: $last"
for key in '"state":"tracking"' '"plane":{' '"n":\[' '"d":' '"H_cam_proj":\[' '"prewarp":\[' '"content":\[' '"ms":'; do
    echo "$last" | grep -q "$key" || fail "last line lacks $key: $last"
done
tracking=$(grep -c '"state":"tracking"' "$tmp/trace.jsonl")
[ "$tracking" -ge 20 ] || fail "only $tracking of 24 frames tracking"

expect_error() {  # expect_error WHAT PATTERN DIR
    if "$bin/keystoned" --replay "$3" --trace "$tmp/bad.jsonl" 2>"$tmp/err"; then
        fail "$1: exited 0"
    fi
    grep -q "$2" "$tmp/err" || fail "$1: message does not mention '$2': $(cat "$tmp/err")"
}

expect_error "missing directory" "$tmp/nope" "$tmp/nope"

cp -r "$tmp/scene" "$tmp/gap"
rm "$tmp/gap/frames/000005.png"
expect_error "missing frame" "000005.png" "$tmp/gap"

cp -r "$tmp/scene" "$tmp/badcal"
sed -i 's/^R:/Rotation:/' "$tmp/badcal/calibration.yml"
expect_error "calibration without R" "calibration.yml: R" "$tmp/badcal"

cp -r "$tmp/scene" "$tmp/badscene"
sed -i 's/^frame_rate:.*/frame_rate: fast/' "$tmp/badscene/scene.yml"
expect_error "bad frame_rate" "frame_rate" "$tmp/badscene"

cp -r "$tmp/scene" "$tmp/badimage"
echo "not a png" >"$tmp/badimage/frames/000003.png"
expect_error "undecodable frame" "000003.png" "$tmp/badimage"

rm -rf "$tmp/scene/frames"/*
expect_error "no frames" "no frames" "$tmp/scene"
echo "replay contract: ok"
