# Helpers shared by the benchmark scripts (source it).
# once FILE CMD...: runs CMD unless FILE exists (outputs already made are reused).
once() { local f="$1"; shift; [[ -f "$f" ]] || "$@"; }
# T LABEL CMD...: runs CMD and prints its wall time and peak memory under LABEL.
T() { /usr/bin/time -f "$1: %e s wall, %M kB peak" "${@:2}"; }
