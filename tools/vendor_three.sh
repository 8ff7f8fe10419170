#!/usr/bin/env bash
# Re-vendor three.js for the viewer (GET /viewer): one minified ES module holding three and OrbitControls,
# built with esbuild from the npm registry, plus three's licence. The service ships the result; no CDN.
# Usage: bash tools/vendor_three.sh [THREE_VERSION]   (needs node and npm; writes service/app/viewer/static/vendor/)
set -euo pipefail
version="${1:-0.187.0}"
esbuild_version="0.27.2"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/service/app/viewer/static/vendor"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
npm init -y >/dev/null
npm install --silent --no-audit --no-fund "three@$version" "esbuild@$esbuild_version"
cat > entry.js <<'JS'
export * from "three";
export { OrbitControls } from "three/addons/controls/OrbitControls.js";
JS
mkdir -p "$out"
npx esbuild entry.js --bundle --minify --format=esm --legal-comments=inline --outfile="$out/three.bundle.min.js"
cp node_modules/three/LICENSE "$out/three.LICENSE"
printf 'three %s (npm), OrbitControls from three/addons; bundled with esbuild %s by tools/vendor_three.sh\n' \
  "$version" "$esbuild_version" > "$out/VERSIONS.txt"
ls -l "$out"
