#!/usr/bin/env bash
# Regenerates the pictures of docs/sonar_images.md (about a minute):  bash docs/gallery/make.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
out=$(mktemp -d)
img=docs/images
mkdir -p "$img"
case_() {  # name, then --set overrides for the start pose
    local name=$1; shift
    hullslam --quiet simulate docs/gallery/gallery.yaml --out "$out/$name" "$@" >/dev/null
    hullslam show "$out/$name" --frame 10 --out "$img/gallery_$name.png" >/dev/null
}
case_ plain --set mission.start.s_m=20 --set mission.start.g_m=8
case_ grating --set mission.start.s_m=40 --set mission.start.g_m=8
case_ anode --set mission.start.s_m=60 --set mission.start.g_m=8
case_ hole --set mission.start.s_m=80 --set mission.start.g_m=7
case_ waterline --set mission.start.s_m=20 --set mission.start.g_m=3
case_ bilge --set mission.start.s_m=120 --set mission.start.g_m=11.5
hullslam --quiet simulate configs/scenarios/quickstart.yaml --out "$out/quickstart" >/dev/null
hullslam show "$out/quickstart" --frame 150 --out "$img/quickstart_show.png" >/dev/null
rm -rf "$out"
echo "wrote $img/gallery_*.png and $img/quickstart_show.png"
