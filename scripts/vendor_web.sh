#!/usr/bin/env bash
# Fetch the JavaScript that `soarobot animate --html` inlines into its page, from the npm registry, at pinned
# versions whose tarballs' SHA-256 are checked, into src/soarobot/render/web/ (package data, committed):
#   three.js 0.182.0 (MIT): build/three.core.min.js, build/three.module.min.js, examples/jsm/controls/OrbitControls.js
#   uPlot 1.6.32 (MIT): dist/uPlot.iife.min.js, dist/uPlot.min.css
# and each package's LICENSE. 0.182.0 is the newest three.js whose tarball still has the minified builds.
# Run from the repository root: bash scripts/vendor_web.sh
set -euo pipefail
cd "$(dirname "$0")/.."
out=src/soarobot/render/web
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

fetch() {  # name version sha256
    (cd "$tmp" && npm pack --silent "$1@$2" >/dev/null)
    local tgz="$tmp/$1-$2.tgz"
    echo "$3  $tgz" | sha256sum --check --quiet || { echo "$1@$2: SHA-256 differs from the pinned one" >&2; exit 1; }
    mkdir -p "$tmp/$1" && tar xzf "$tgz" -C "$tmp/$1"
}

fetch three 0.182.0 c3647e658e5a98b9aba0b16807e04bb5b8b163a4cc9b65e1e8e04cd6f211c650
fetch uplot 1.6.32 4b8a8191e425658e3ea8c8c1314b0fc679c861ee3a1af2b20c7b16ba50b5133d

mkdir -p "$out"
cp "$tmp/three/package/build/three.core.min.js" "$tmp/three/package/build/three.module.min.js" \
   "$tmp/three/package/examples/jsm/controls/OrbitControls.js" "$out/"
cp "$tmp/three/package/LICENSE" "$out/LICENSE.three.txt"
cp "$tmp/uplot/package/dist/uPlot.iife.min.js" "$tmp/uplot/package/dist/uPlot.min.css" "$out/"
cp "$tmp/uplot/package/LICENSE" "$out/LICENSE.uplot.txt"
cat > "$out/VERSIONS.txt" <<TXT
three 0.182.0 (npm tarball SHA-256 c3647e658e5a98b9aba0b16807e04bb5b8b163a4cc9b65e1e8e04cd6f211c650)
uplot 1.6.32 (npm tarball SHA-256 4b8a8191e425658e3ea8c8c1314b0fc679c861ee3a1af2b20c7b16ba50b5133d)
Written by scripts/vendor_web.sh; do not edit by hand.
TXT
ls -l "$out"
