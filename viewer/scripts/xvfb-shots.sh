#!/usr/bin/env bash
# Opens the real window under Xvfb on each given file, waits, and saves a screenshot of the
# screen (ImageMagick `import`) to OUT_DIR (default viewer/target/xvfb). Needs xvfb, imagemagick.
# Usage: scripts/xvfb-shots.sh BIN WAIT_SECONDS FILE...
set -u
bin=$1; wait_s=$2; shift 2
out=${OUT_DIR:-target/xvfb}
mkdir -p "$out"
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
Xvfb :77 -screen 0 1280x800x24 >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2>/dev/null' EXIT
sleep 1
export DISPLAY=:77
i=0
for f in "$@"; do
  i=$((i+1))
  "$bin" --size 1280x800 "$f" > "$out/run-$i.log" 2>&1 &
  app=$!
  sleep "$wait_s"
  if kill -0 $app 2>/dev/null; then
    import -window root "$out/shot-$i.png" && echo "ok   $f -> $out/shot-$i.png"
    kill $app; wait $app 2>/dev/null
  else
    echo "FAIL $f (exited early; see $out/run-$i.log)"
  fi
done
