#!/usr/bin/env bash
# Build the desktop bundle, one folder: packaging/dist/toonstudio/ with the program `toonstudio`,
# its Python, Qt (and its plugins), moderngl's EGL and X11 backends, OpenCV and the sample, plus
# share/ (the .desktop file, the icons, the AppStream metainfo) to copy into ~/.local/share.
# Run it with a Python that has toonstudio's dependencies (pip install -e .); it adds PyInstaller.
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
PYTHON="${PYTHON:-python3}"
APP_ID=io.github.toonstudio.Toonstudio
"$PYTHON" -m PyInstaller --version >/dev/null 2>&1 || "$PYTHON" -m pip install -q "pyinstaller>=6.0"
"$PYTHON" -m PyInstaller --noconfirm --clean --log-level WARN \
  --distpath "$HERE/dist" --workpath "$HERE/build" "$HERE/toonstudio.spec"
BUNDLE="$HERE/dist/toonstudio"
ICONS="$HERE/../toonstudio/data/icons"
install -Dm644 "$HERE/$APP_ID.desktop" "$BUNDLE/share/applications/$APP_ID.desktop"
install -Dm644 "$HERE/$APP_ID.metainfo.xml" "$BUNDLE/share/metainfo/$APP_ID.metainfo.xml"
install -Dm644 "$ICONS/toonstudio.svg" "$BUNDLE/share/icons/hicolor/scalable/apps/$APP_ID.svg"
for png in "$ICONS"/toonstudio-*.png; do
  size="${png##*-}"; size="${size%.png}"
  install -Dm644 "$png" "$BUNDLE/share/icons/hicolor/${size}x${size}/apps/$APP_ID.png"
done
echo "built $BUNDLE ($(du -sh "$BUNDLE" | cut -f1))"
