#!/usr/bin/env bash
# A screenshot of a session in Foxglove Studio's 3D panel, headless, offline:
#   tools/foxglove-screenshot/shoot.sh SESSION.mcap OUT.png [SECONDS_INTO_THE_SESSION]
# Foxglove Studio 1.48.0's open-source core (npm @foxglove/studio-base, MPL-2.0) ships a built
# browser bundle; index.html + main.js host it (in-memory settings, the layout
# docs/foxglove-layout.json), serve.py serves it with HTTP Range (the MCAP reader needs it) and
# shot.js drives Debian's Chromium with playwright-core. Needs node/npm and chromium
# (`apt-get install chromium`); downloads ~60 MB of npm packages into target/foxglove-screenshot
# once. Not part of CI: docs/foxglove-3d.png was made with it.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$here/../.."
session="$(realpath "$1")"
out="$(realpath -m "$2")"
at="${3:-40}"
work="$root/target/foxglove-screenshot"
port="${PORT:-8767}"

command -v chromium >/dev/null || { echo "needs chromium (apt-get install chromium)" >&2; exit 1; }
mkdir -p "$work/pkg" "$work/web"
if [ ! -d "$work/pkg/studio/package/assets" ]; then
  (cd "$work/pkg" && npm pack --silent @foxglove/studio-base@1.48.0 react@17.0.2 react-dom@17.0.2 >/dev/null \
    && mkdir -p studio react reactdom \
    && tar xzf foxglove-studio-base-1.48.0.tgz -C studio \
    && tar xzf react-17.0.2.tgz -C react && tar xzf react-dom-17.0.2.tgz -C reactdom)
fi
if [ ! -d "$work/node_modules/playwright-core" ]; then
  (cd "$work" && npm install --silent --no-save playwright-core@1.49.1 >/dev/null)
fi
web="$work/web"
ln -sfn "$work/pkg/studio/package/assets" "$web/assets"
cp "$work/pkg/react/package/umd/react.production.min.js" "$work/pkg/reactdom/package/umd/react-dom.production.min.js" "$web/"
cp "$here/index.html" "$here/main.js" "$web/"
cp "$root/docs/foxglove-layout.json" "$web/layout.json"
cp "$session" "$web/session.mcap"
cp "$here/shot.js" "$work/shot.js"

python3 "$here/serve.py" "$web" "$port" 2>"$work/serve.log" &
server=$!
trap 'kill $server 2>/dev/null' EXIT
sleep 1
# A session's clock starts at 0: second S of it is S seconds after the Unix epoch.
time="$(date -u -d "@$at" +%Y-%m-%dT%H:%M:%S.000000000Z)"
base="http://127.0.0.1:$port/"
url="${base}index.html?ds=remote-file&ds.url=${base}session.mcap&layoutId=engram&time=${time}"
(cd "$work" && nice -n 5 node shot.js "$url" "$out")
