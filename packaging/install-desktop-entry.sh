#!/usr/bin/env bash
# Put CLR3D in the desktop's application menu, for the current user.
#   packaging/install-desktop-entry.sh [--exec PATH] [--uninstall]
# Installs packaging/clr3d.desktop into $XDG_DATA_HOME/applications and the icon
# (assets/icons/clr3d.png and .svg) into $XDG_DATA_HOME/icons/hicolor/{256x256,scalable}/apps;
# XDG_DATA_HOME defaults to ~/.local/share. The entry's Exec and TryExec name the program by its
# absolute path (a venv's bin/ is rarely on the desktop's PATH): --exec PATH, else .venv/bin/clr3d-gui
# of this checkout, else `clr3d-gui` found on PATH, else the PyInstaller bundle
# dist/bundle/clr3d/clr3d-gui. --uninstall removes the three files again.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${XDG_DATA_HOME:-${HOME:?HOME is not set}/.local/share}
APPS="$DATA/applications"
ICONS="$DATA/icons/hicolor"
FILES=("$APPS/clr3d.desktop" "$ICONS/256x256/apps/clr3d.png" "$ICONS/scalable/apps/clr3d.svg")

EXEC=""
UNINSTALL=0
while [ $# -gt 0 ]; do
    case "$1" in
        --exec) EXEC=${2:?--exec needs a path}; shift 2 ;;
        --uninstall) UNINSTALL=1; shift ;;
        -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "install-desktop-entry: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

refresh_caches() {
    if command -v update-desktop-database >/dev/null; then update-desktop-database -q "$APPS" || true; fi
    if command -v gtk-update-icon-cache >/dev/null; then gtk-update-icon-cache -q -t "$ICONS" 2>/dev/null || true; fi
}

if [ "$UNINSTALL" = 1 ]; then
    rm -f "${FILES[@]}"
    refresh_caches
    echo "install-desktop-entry: removed the CLR3D entry and icons from $DATA" >&2
    exit 0
fi

if [ -z "$EXEC" ]; then
    for candidate in .venv/bin/clr3d-gui "$(command -v clr3d-gui || true)" dist/bundle/clr3d/clr3d-gui; do
        if [ -n "$candidate" ] && [ -x "$candidate" ]; then EXEC=$candidate; break; fi
    done
fi
if [ -z "$EXEC" ] || [ ! -x "$EXEC" ] || [ -d "$EXEC" ]; then
    echo "install-desktop-entry: no clr3d-gui program found${EXEC:+ at '$EXEC'}; run packaging/setup-env.sh" \
         "or pass --exec PATH" >&2
    exit 2
fi
EXEC=$(cd "$(dirname "$EXEC")" && pwd)/$(basename "$EXEC")
case "$EXEC" in
    *[\"\`\$\\]*) echo "install-desktop-entry: the path '$EXEC' has characters a desktop entry cannot hold" >&2; exit 2 ;;
esac
for f in packaging/clr3d.desktop assets/icons/clr3d.png assets/icons/clr3d.svg; do
    [ -f "$f" ] || { echo "install-desktop-entry: $f is missing (icons: python packaging/make_icon.py)" >&2; exit 2; }
done

# Desktop-entry quoting: an Exec argument with spaces goes in double quotes; TryExec is a plain path.
QUOTED=$EXEC
case "$EXEC" in *[[:space:]]*) QUOTED="\"$EXEC\"" ;; esac

# Each file is written beside its destination, then renamed into place.
put() {  # put SOURCE DEST
    mkdir -p "$(dirname "$2")"
    install -m 644 "$1" "$2.tmp-$$"
    mv -f "$2.tmp-$$" "$2"
}
mkdir -p "$APPS"
# In Exec a literal % is written %%; both values are escaped for sed's replacement text.
SED_EXEC=$(printf '%s' "${QUOTED//%/%%}" | sed 's/[&|]/\\&/g')
SED_TRY=$(printf '%s' "$EXEC" | sed 's/[&|]/\\&/g')
sed -e "s|^Exec=clr3d-gui|Exec=$SED_EXEC|" -e "s|^TryExec=clr3d-gui\$|TryExec=$SED_TRY|" \
    packaging/clr3d.desktop > "$APPS/clr3d.desktop.tmp-$$"
chmod 644 "$APPS/clr3d.desktop.tmp-$$"
mv -f "$APPS/clr3d.desktop.tmp-$$" "$APPS/clr3d.desktop"
put assets/icons/clr3d.png "$ICONS/256x256/apps/clr3d.png"
put assets/icons/clr3d.svg "$ICONS/scalable/apps/clr3d.svg"
if command -v desktop-file-validate >/dev/null; then desktop-file-validate "$APPS/clr3d.desktop"; fi
refresh_caches
echo "install-desktop-entry: installed $APPS/clr3d.desktop (Exec=$QUOTED) and the icons under $ICONS" >&2
