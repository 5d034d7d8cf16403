#!/usr/bin/env bash
# Takes a headless-Chromium screenshot of an HTML replay (`wholearm replay … --out X.html`).
#
#   scripts/screenshot.sh REPLAY.html OUT.png [WIDTHxHEIGHT] [FRAME]
#
# FRAME is a frame number or `last` (default): the page opens at `#frame=FRAME`.
# Chromium comes from the distribution's packages: if no chromium is on the PATH, the
# script installs Debian's `chromium` package with apt-get (non-interactive; as root,
# or through sudo).
set -euo pipefail

if [ $# -lt 2 ]; then
    echo "usage: $0 REPLAY.html OUT.png [WIDTHxHEIGHT] [FRAME]" >&2
    exit 2
fi
html=$1
out=$2
size=${3:-1160x860}
frame=${4:-last}

if [ ! -f "$html" ]; then
    echo "$0: $html: no such file" >&2
    exit 1
fi
case $size in
    *x*) width=${size%x*}; height=${size#*x} ;;
    *) echo "$0: size $size: expected WIDTHxHEIGHT, e.g. 1160x860" >&2; exit 2 ;;
esac

find_chromium() {
    for c in chromium chromium-browser google-chrome; do
        if command -v "$c" >/dev/null 2>&1; then
            command -v "$c"
            return 0
        fi
    done
    return 1
}

if ! browser=$(find_chromium); then
    echo "$0: installing chromium from the distribution's packages" >&2
    sudo=""
    if [ "$(id -u)" != 0 ]; then
        sudo="sudo"
    fi
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get update -qq
    $sudo apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core >/dev/null
    browser=$(find_chromium)
fi

mkdir -p "$(dirname "$out")"
url="file://$(realpath "$html")#frame=$frame"
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
# --no-sandbox: headless runs as root in containers; the page is a local file.
"$browser" --headless=new --no-sandbox --disable-gpu --hide-scrollbars \
    --user-data-dir="$profile" --window-size="$width,$height" \
    --virtual-time-budget=3000 --screenshot="$(realpath -m "$out")" "$url" \
    >/dev/null 2>&1
if [ ! -s "$out" ]; then
    echo "$0: chromium wrote no screenshot to $out" >&2
    exit 1
fi
echo "wrote $out"
