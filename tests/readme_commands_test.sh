#!/usr/bin/env bash
# Every command in README.md's ```sh blocks, run as written in a fresh copy of the checkout
# (the tree at HEAD, with the README under test on top), one after another, each expected to
# exit 0. The copy's build/ is a link to the existing build, so nothing is rebuilt. The two
# set-up commands are marked `# setup` in the README and skipped; a `# setup` mark on any
# other command is an error, so that a failing command cannot be hidden that way. The README
# must also still show each use (simulate, plot, replay, live, compare), so an extraction
# that found nothing cannot pass.
# Usage: tests/readme_commands_test.sh BUILD_DIR SOURCE_DIR [README]
#   README: the file whose commands are run (default SOURCE_DIR/README.md)
set -euo pipefail
BUILD=$(cd "${1:?usage: readme_commands_test.sh BUILD_DIR SOURCE_DIR [README]}" && pwd)
SRC=$(cd "${2:?usage: readme_commands_test.sh BUILD_DIR SOURCE_DIR [README]}" && pwd)
README=${3:-$SRC/README.md}
PER_COMMAND_TIMEOUT=${PER_COMMAND_TIMEOUT:-120}
[[ -f $README ]] || { echo "readme_commands: FAIL: $README not found" >&2; exit 1; }
[[ -x $BUILD/bin/tcmpc-ibvs ]] || { echo "readme_commands: FAIL: $BUILD/bin/tcmpc-ibvs not built" >&2; exit 1; }

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
clone=$tmp/checkout
mkdir -p "$clone"
if git -C "$SRC" rev-parse --verify -q HEAD >/dev/null; then
  git -C "$SRC" archive HEAD | tar -x -C "$clone"
else
  # Not a git checkout (an unpacked release): copy it without its build and run folders.
  tar -C "$SRC" --exclude=./build --exclude=./runs -cf - . | tar -x -C "$clone"
fi
cp "$README" "$clone/README.md"
rm -rf "$clone/build"
ln -s "$BUILD" "$clone/build"

# The commands: the lines of ```sh / ```bash / ```shell blocks, with backslash-continued
# lines joined and empty lines dropped, one command per line of $tmp/commands.
awk '
  /^```(sh|bash|shell)[[:space:]]*$/ { inblock = 1; next }
  /^```/ { if (inblock && pending != "") { print pending; pending = "" } inblock = 0; next }
  inblock {
    line = $0
    if (line ~ /\\$/) { sub(/\\$/, "", line); pending = pending line; next }
    line = pending line; pending = ""
    if (line ~ /^[[:space:]]*$/) next
    print line
  }
' "$README" >"$tmp/commands"

failures=0
fail() {
  echo "readme_commands: FAIL: $*" >&2
  failures=$((failures + 1))
}

ran=0
n=0
while IFS= read -r cmd; do
  n=$((n + 1))
  if [[ $cmd =~ \#[[:space:]]*setup([[:space:]]|:|$) ]]; then
    bare=${cmd%%#*}
    bare=$(echo "$bare" | xargs)
    case $bare in
      scripts/demo.sh | scripts/test.sh) echo "readme_commands: skipped (set-up): $bare" ;;
      *) fail "only scripts/demo.sh and scripts/test.sh may be marked '# setup', not: $cmd" ;;
    esac
    continue
  fi
  log=$tmp/command-$n.log
  start=$(date +%s.%N)
  set +e
  (cd "$clone" && timeout "$PER_COMMAND_TIMEOUT" bash -c "$cmd") </dev/null >"$log" 2>&1
  rc=$?
  set -e
  secs=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
  ran=$((ran + 1))
  if ((rc == 0)); then
    echo "readme_commands: ok (${secs} s): $cmd"
  else
    fail "exit $rc after ${secs} s: $cmd"
    tail -n 15 "$log" | sed 's/^/    /' >&2
    if [[ $cmd == *" live "* ]]; then
      echo "    (live runs at real time against the simulated autopilot: on a machine loaded far" \
        "beyond its cores its threads can starve and the link fault is then real; rerun when idle)" >&2
    fi
  fi
done <"$tmp/commands"

# The uses the README promises, each shown by at least one command that ran.
for use in 'build/bin/tcmpc-ibvs simulate' 'scripts/plot.py' 'build/bin/tcmpc-ibvs replay' \
  'build/bin/tcmpc-ibvs live' 'build/bin/tcmpc-ibvs compare'; do
  grep -v '#[[:space:]]*setup' "$tmp/commands" | grep -qF -- "$use" ||
    fail "README.md has no command running '$use' in its sh blocks"
done
((ran > 0)) || fail "no command found in README.md's sh blocks"

if ((failures)); then
  echo "readme_commands: $failures failure(s) of $ran command(s) run" >&2
  exit 1
fi
echo "readme_commands: all $ran commands exited 0"
