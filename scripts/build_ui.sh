#!/usr/bin/env bash
# Vendors the operator screen's browser dependencies (three.js, pinned exactly in
# src/swarmpaint/ui/web/package.json) into src/swarmpaint/ui/static/vendor/, so that the page
# works offline and without a CDN. Installs from the npm registry once; does nothing (in well under
# a second) when the vendored copy already matches the pinned version.
set -euo pipefail
cd "$(dirname "$0")/.."

WEB=src/swarmpaint/ui/web
VENDOR=src/swarmpaint/ui/static/vendor/three
want=$(sed -n 's/.*"three": *"\([^"]*\)".*/\1/p' "$WEB/package.json")
if [ -z "$want" ]; then
  echo "build_ui: no exact three.js version found in $WEB/package.json" >&2
  exit 1
fi

if [ "$(cat "$VENDOR/VERSION" 2>/dev/null)" = "$want" ]; then
  exit 0
fi

have=$(sed -n 's/.*"version": *"\([^"]*\)".*/\1/p' "$WEB/node_modules/three/package.json" 2>/dev/null || true)
if [ "$have" != "$want" ]; then
  if ! command -v npm >/dev/null 2>&1; then
    echo "build_ui: npm is needed once to fetch three.js $want (apt-get install npm)" >&2
    exit 1
  fi
  echo "build_ui: installing three.js $want from npm"
  (cd "$WEB" && npm install --no-package-lock --no-audit --no-fund --silent)
fi

src=$WEB/node_modules/three
mkdir -p "${VENDOR%/*}"
tmp=$(mktemp -d "${VENDOR%/*}/.three.XXXXXX")
chmod 755 "$tmp"
mkdir -p "$tmp/addons/controls"
cp "$src/build/three.module.js" "$src/build/three.core.js" "$tmp/"
cp "$src/examples/jsm/controls/OrbitControls.js" "$tmp/addons/controls/"
cp "$src/LICENSE" "$tmp/LICENSE"
echo "$want" > "$tmp/VERSION"
rm -rf "$VENDOR"
mv "$tmp" "$VENDOR"
echo "build_ui: vendored three.js $want into $VENDOR"
