#!/usr/bin/env bash
# Regenerates data/template/: sinew's muscle-curve and marker-layout template on its template
# face, an actor package (actor.json, neutral.obj, muscles.json, markers.json, parts/) that
# `sinew actor import` transfers onto a studio's actor (docs/actor.md). It is the synthetic
# generator's default face at a modest resolution, so the files stay small.
# Usage: scripts/make_template.sh [path/to/sinew]   (default: build/sinew)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build/sinew}
vertices=${SINEW_TEMPLATE_VERTICES:-5000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" -q synth actor --out "$tmp/synth" --vertices "$vertices" --frames 48 --seed 1 --threads 1 >/dev/null
rm -rf data/template.new
mkdir -p data/template.new
cp -r "$tmp/synth/actor/." data/template.new/
rm -f data/template.new/synth.json
# The generator's face mask cuts through a few curve ends (platysma, lateral frontalis): widen it
# to every vertex of a triangle that carries a curve point, so the template's curves lie in its
# face mask (the transfer carries the mask with them).
python3 - data/template.new <<'PY'
import json, sys
d = sys.argv[1]
faces = [[int(x.split('/')[0]) - 1 for x in l.split()[1:4]] for l in open(d + '/neutral.obj') if l.startswith('f ')]
actor = json.load(open(d + '/actor.json'))
mask = set(actor['face_mask'])
for m in json.load(open(d + '/muscles.json'))['muscles']:
    for p in m['points']:
        mask.update(faces[p['triangle']])
actor['face_mask'] = sorted(mask)
json.dump(actor, open(d + '/actor.json', 'w'), indent=1)
PY
rm -rf data/template
mv data/template.new data/template
echo "wrote data/template ($(du -sh data/template | cut -f1)):"
ls -l data/template data/template/parts
