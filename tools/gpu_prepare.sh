#!/usr/bin/env bash
# Prepare, on this CPU machine, everything a borrowed GPU's training run needs
# (docs/gpu_training.md): the GPU's minutes then go to training, not to building data.
#
#   1. data/ft.h5, the fine-tune data of the shipped cnn, built by the three commands of its
#      model card (src/visuotactile/models/weights/cnn.md, the `data:` line; kept if it exists);
#   2. gpu/ft.h5, the same views packed smaller by tools/pack_dataset.py (checked equal);
#   3. .whl/, the one package the training path needs that the GPU machine's image lacks;
#   4. the size of what travels (the tracked files, gpu/ and .whl/), against the 64 MiB the
#      device tool carries.
#
# Environment (defaults in brackets):
#   PY       the interpreter with visuotactile installed [.venv/bin/python]
#   WORKERS  build processes [2]
#   SHARED   the YCB meshes [../shared/ycb]
#
# About 10 minutes on a 2-core machine. Every step is kept once done, so a second call
# only repeats what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
WORKERS=${WORKERS:-2}
SHARED=${SHARED:-../shared/ycb}
VT=("$PY" -m visuotactile.cli)
mkdir -p data gpu .whl

# the sensing flags of both builds, as in the model card
sensing=(--touch-model mixed --noise mixed --distance 0.5:1.5 --moves 10:10 --contact-error 0.003)
# each build resumes an interrupted call of itself (finished meshes are kept), and a finished
# file is not built again
[ -f data/ft.h5 ] || [ -f data/ycb_ft.h5 ] || "${VT[@]}" dataset build --meshes "$SHARED" \
    --views-per-mesh 60 --holdout-meshes 0.19 --seed 0 "${sensing[@]}" --workers "$WORKERS" \
    --out data/ycb_ft.h5
[ -f data/ft.h5 ] || [ -f data/proc_solid_ft.h5 ] || "${VT[@]}" dataset build --procedural 150 \
    --categories box,can,ball,cone,torus,superquadric,bottle --views-per-mesh 20 \
    --holdout-meshes 0 --seed 1 "${sensing[@]}" --workers 1 --out data/proc_solid_ft.h5
[ -f data/ft.h5 ] || "${VT[@]}" dataset merge data/ycb_ft.h5 data/proc_solid_ft.h5 --out data/ft.h5
"${VT[@]}" dataset info data/ft.h5 | head -n 5

[ -f gpu/ft.h5 ] || "$PY" tools/pack_dataset.py data/ft.h5 gpu/ft.h5

if ! ls .whl/trimesh-*.whl >/dev/null 2>&1; then
    # the machine's image runs Python 3.12; trimesh is pure Python
    "$PY" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
        --implementation cp --platform manylinux2014_x86_64 -d .whl trimesh==5.2.5
fi

tracked=$(git ls-files -z | xargs -0 stat -c %s | awk '{s+=$1} END {print s}')
carried=$(du -sb gpu .whl | awk '{s+=$1} END {print s}')
total=$((tracked + carried))
awk -v t="$tracked" -v c="$carried" -v s="$total" 'BEGIN {
    printf "travels: %.1f MiB (tracked %.1f, gpu/ and .whl/ %.1f) of 64 MiB\n",
        s / 2^20, t / 2^20, c / 2^20 }'
if [ "$total" -gt $((64 * 1024 * 1024)) ]; then
    echo "over the 64 MiB the device tool carries: shrink gpu/ft.h5 or the tracked files" >&2
    exit 1
fi
echo "ready: run(command=\"BUDGET_S=420 CNN_ARGS='--width 2' DEPTH_ARGS='--width 2' bash tools/gpu_train.sh\", carry=[\"gpu\", \".whl\"], timeout_s=560)"
