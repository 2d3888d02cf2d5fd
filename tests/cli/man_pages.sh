#!/bin/sh
# The man pages (man/*.scd) against the programs: every option that
# `keystoned --help`, `keystonectl --help` and `keystone-tool --help` print
# is described (in bold, *--option*) in the program's page, every command
# of keystonectl and keystone-tool has its entry, and every table and key
# that daemon/config.cpp reads is in keystoned.conf(5).
#
# usage: sh tests/cli/man_pages.sh BUILD_DIR/bin
set -u
bin=${1:?usage: man_pages.sh BUILD_DIR/bin}
src=$(cd "$(dirname "$0")/../.." && pwd)
man=$src/man
tmp=$(mktemp -d) || exit 1
trap 'rm -rf "$tmp"' EXIT INT TERM
missing=0
miss() { echo "FAIL: $1 does not describe $2"; missing=$((missing + 1)); }

# The options a --help text names: --word tokens and -h.
options() { grep -o -- '-\(-[a-z][a-z0-9-]*\|h\)\b' "$1" | sort -u; }
# (keystone-tool's options are described in the entries of its commands.)

for prog in keystoned keystonectl keystone-tool; do
    page=$(ls "$man/$prog".[0-9].scd 2>/dev/null) || { echo "FAIL: no man page for $prog"; exit 1; }
    "$bin/$prog" --help >"$tmp/$prog.help" 2>&1 || { echo "FAIL: $prog --help exited $?"; exit 1; }
    [ -s "$tmp/$prog.help" ] || { echo "FAIL: $prog --help printed nothing"; exit 1; }
    # Described: on an entry line (one that starts in bold), not only in
    # the synopsis (the lines that start with the program's name).
    for opt in $(options "$tmp/$prog.help") --version; do
        awk -v o="*$opt*" -v p="*$prog*" '/^\*/ && index($0, p) != 1 && index($0, o) { found = 1 } END { exit !found }' "$page" ||
            miss "${page#"$src/"}" "$opt"
    done
done

# Commands: the first word of each indented line under "commands:", and the
# alternatives after "|" (pause | resume).
commands() {
    awk '/^commands:/ { on = 1; next } /^[^ ]/ { on = 0 }
         on && /^  [a-z]/ { print $1; for (i = 2; i < NF; i++) if ($i == "|" && $(i + 1) ~ /^[a-z]/) print $(i + 1) }' "$1" | sort -u
}
for prog in keystonectl keystone-tool; do
    page=$(ls "$man/$prog".[0-9].scd)
    n=0
    for cmd in $(commands "$tmp/$prog.help"); do
        n=$((n + 1))
        # An entry: a line that starts in bold and has *CMD* or *CMD ... in it.
        awk -v c="$cmd" '/^\*/ && (index($0, "*" c "*") || index($0, "*" c " ")) { found = 1 } END { exit !found }' "$page" ||
            miss "${page#"$src/"}" "command $cmd"
    done
    [ "$n" -gt 2 ] || { echo "FAIL: found only $n commands in $prog --help"; exit 1; }
done

# keystoned.conf(5): the tables (kTables) and the keys of each r.read block.
conf=$man/keystoned.conf.5.scd
tables=$(sed -n 's/.*kTables\[\] = {\(.*\)};.*/\1/p' "$src/daemon/config.cpp" | tr -d '" ' | tr , ' ')
[ -n "$tables" ] || { echo "FAIL: no tables found in daemon/config.cpp"; exit 1; }
for t in $tables; do
    grep -qF -- "# [$t]" "$conf" || miss "man/keystoned.conf.5.scd" "table [$t]"
done
keys=$(grep -o '^ *{"[a-z_]*", \(r\.\|\[\|contentKind\)' "$src/daemon/config.cpp" | sed 's/^ *{"\([a-z_]*\)".*/\1/' | sort -u)
[ "$(echo "$keys" | wc -w)" -gt 10 ] || { echo "FAIL: too few keys found in daemon/config.cpp"; exit 1; }
for k in $keys; do
    grep -qF -- "*$k*" "$conf" || miss "man/keystoned.conf.5.scd" "key $k"
done

[ "$missing" -eq 0 ] || exit 1
echo "man pages: ok"
