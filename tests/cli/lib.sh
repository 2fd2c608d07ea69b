# Helpers for CLI integration tests: assertions that print what went wrong.
set -uo pipefail
BUILD_DIR="$1"
BIN="$BUILD_DIR/stages"
WORK="$(mktemp -d "${TMPDIR:-/tmp}/vloc_cli.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
FAILURES=0
CHECKS=0

fail() { echo "FAIL: $*"; FAILURES=$((FAILURES + 1)); }

# expect_exit CODE CMD...: runs CMD, stores stdout/stderr in $OUT/$ERR, checks the exit code.
expect_exit() {
  local want="$1"; shift
  CHECKS=$((CHECKS + 1))
  "$@" >"$WORK/stdout" 2>"$WORK/stderr"
  local got=$?
  OUT="$(cat "$WORK/stdout")"
  ERR="$(cat "$WORK/stderr")"
  if [[ "$got" != "$want" ]]; then
    fail "'$*' exited $got, expected $want; stderr: $ERR"
  fi
}

# expect_contains HAYSTACK NEEDLE WHAT
expect_contains() {
  CHECKS=$((CHECKS + 1))
  if [[ "$1" != *"$2"* ]]; then fail "$3: expected to contain '$2', got: $1"; fi
}

expect_lines() {  # expect_lines TEXT N WHAT
  CHECKS=$((CHECKS + 1))
  local n
  n=$(printf '%s' "$1" | grep -c '')
  if [[ "$n" != "$2" ]]; then fail "$3: expected $2 line(s), got $n: $1"; fi
}

finish() {
  local passed=$((CHECKS - FAILURES))
  echo "$passed passed, $FAILURES failed"
  [[ "$FAILURES" == 0 ]]
}
