#!/usr/bin/env bash
# Smoke-test the built bundle (default packaging/dist/toonstudio/toonstudio) offscreen: --version,
# demo --out DIR, export to .3dm and gui --screenshot, checking what each writes; prints the
# bundle's size and how long the program takes to start.
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
APP="${1:-$HERE/dist/toonstudio/toonstudio}"
BUNDLE="$(dirname "$APP")"
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
export QT_QPA_PLATFORM=offscreen TOONSTUDIO_CONFIG_DIR="$OUT/config" TOONSTUDIO_DATA_DIR="$OUT/data"
fail() { echo "smoke: FAIL: $*" >&2; exit 1; }
now() { date +%s.%N; }
seconds() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
is_png() { [ "$(head -c 8 "$1" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] || fail "$1 is not a PNG"; }

t0=$(now)
version="$("$APP" --version)"
t1=$(now)
[[ "$version" =~ ^toonstudio\ [0-9]+\.[0-9]+ ]] || fail "--version printed '$version'"

"$APP" demo --out "$OUT/demo" > "$OUT/demo.log" 2>&1 || { cat "$OUT/demo.log"; fail "demo"; }
t2=$(now)
for f in model.json model.glb model.obj model.mtl report.json contact_sheet.png; do
  [ -s "$OUT/demo/$f" ] || fail "demo wrote no $f"
done
is_png "$OUT/demo/contact_sheet.png"
grep -q '"parts": [2-9]' "$OUT/demo/report.json" || fail "the demo's model has fewer than 2 parts"
[ "$(head -c 4 "$OUT/demo/model.glb")" = "glTF" ] || fail "model.glb is not binary glTF"

"$APP" export "$OUT/demo/model.json" --out "$OUT/model.3dm" > /dev/null || fail "export to .3dm"
[ "$(head -c 24 "$OUT/model.3dm")" = "3D Geometry File Format " ] || fail "model.3dm is not a 3dm file"

SAMPLE="$BUNDLE/_internal/toonstudio/data/samples/bruno/project.json"
t3=$(now)
"$APP" gui "$SAMPLE" --screenshot "$OUT/shot.png" --size 900x600 > "$OUT/gui.log" 2>&1 \
  || { cat "$OUT/gui.log"; fail "gui --screenshot"; }
t4=$(now)
is_png "$OUT/shot.png"
width=$((16#$(od -An -tx1 -j16 -N4 "$OUT/shot.png" | tr -d ' \n')))
[ "$width" -ge 900 ] || fail "the screenshot is $width px wide"

APP_ID=io.github.toonstudio.Toonstudio
for f in "applications/$APP_ID.desktop" "metainfo/$APP_ID.metainfo.xml" "icons/hicolor/scalable/apps/$APP_ID.svg" \
         "icons/hicolor/256x256/apps/$APP_ID.png"; do
  [ -s "$BUNDLE/share/$f" ] || fail "the bundle has no share/$f"
done
if command -v desktop-file-validate > /dev/null; then        # Debian's desktop-file-utils
  desktop-file-validate "$BUNDLE/share/applications/$APP_ID.desktop" || fail "the .desktop file"
fi
if command -v appstreamcli > /dev/null; then                  # Debian's appstream
  appstreamcli validate --no-net "$BUNDLE/share/metainfo/$APP_ID.metainfo.xml" > /dev/null || fail "the metainfo"
fi

echo "smoke: ok: $version; bundle $(du -sh "$BUNDLE" | cut -f1) in $BUNDLE"
echo "smoke: start (--version) $(seconds "$t0" "$t1") s; demo $(seconds "$t1" "$t2") s;" \
     "gui open, model built and screenshot $(seconds "$t3" "$t4") s"
