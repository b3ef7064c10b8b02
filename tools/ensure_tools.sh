#!/usr/bin/env bash
# Make sure the tools a make target needs are there; install the missing ones with apt-get.
# Usage: tools/ensure_tools.sh CHECK=PACKAGE ...   CHECK is a command name, or an absolute path
# of a file the package provides.  Exits 1, naming what is missing, when it cannot get them.
set -u
have() { case "$1" in /*) [ -e "$1" ] ;; *) command -v "$1" >/dev/null 2>&1 ;; esac; }
missing=""
for pair in "$@"; do
    have "${pair%%=*}" || missing="$missing ${pair#*=}"
done
[ -z "$missing" ] && exit 0
echo "ensure_tools: installing:$missing"
if command -v apt-get >/dev/null 2>&1; then
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null 2>&1; then sudo="sudo -n"; else echo "ensure_tools: not root and no sudo" >&2; fi
    fi
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get update -qq && $sudo apt-get install -y -qq $missing >/dev/null \
        || echo "ensure_tools: apt-get install$missing failed" >&2
else
    echo "ensure_tools: no apt-get on this machine" >&2
fi
fail=0
for pair in "$@"; do
    if ! have "${pair%%=*}"; then
        echo "ensure_tools: error: ${pair%%=*} is still missing (Debian package ${pair#*=}); install it and rerun" >&2
        fail=1
    fi
done
exit $fail
