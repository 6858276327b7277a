#!/usr/bin/env bash
# Rebuild scenes/jet_openfoam/internal.vtu from a clean copy of case/.
#
# OpenFOAM version used: OpenFOAM v1912 (openfoam.com), Debian packages
# openfoam / libopenfoam 1912.200626-1+b1 (binaries in /usr/bin).
# Runtime: about 45 s of one core (1588 time steps, 2400 cells).
#
# usage: scenes/jet_openfoam/make.sh [RUN_DIR]
#   RUN_DIR: where to copy and run the case (default: a new mktemp dir);
#            it must not exist yet. The logs stay there.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
RUN_DIR="${1:-$(mktemp -d -t jet_openfoam.XXXXXX)/case}"
if [[ -e "$RUN_DIR" ]]; then
    echo "make.sh: $RUN_DIR exists; give a new directory" >&2
    exit 1
fi

# OpenFOAM environment. The Debian binaries only need WM_PROJECT_DIR to find
# etc/controlDict; sourcing /usr/share/openfoam/etc/bashrc fails on Debian
# (it calls bin/foamCleanPath, which the package does not ship).
export WM_PROJECT_DIR="${WM_PROJECT_DIR:-/usr/share/openfoam}"

# 1. Clean copy of the case (0/, constant/, system/ only; no mesh, no results).
mkdir -p "$(dirname "$RUN_DIR")"
cp -r "$HERE/case" "$RUN_DIR"
cd "$RUN_DIR"
echo "make.sh: running in $RUN_DIR"

# 2. Mesh: 5-degree axisymmetric wedge, 60 x 40 cells, graded 8:1 toward the
#    plate (system/blockMeshDict). checkMesh only reports.
blockMesh > log.blockMesh 2>&1
checkMesh > log.checkMesh 2>&1

# 3. No setFields: the domain starts as still air (0/alpha.water = 0) and the
#    jet enters through the inlet patch (U = 10 m/s, alpha.water = 1).

# 4. Laminar VOF solve, t = 0 .. 5 ms, maxCo = maxAlphaCo = 0.5; only the
#    final time (0.005) is written. The plate-load history goes to
#    postProcessing/plateLoad/0/surfaceFieldValue.dat.
interFoam > log.interFoam 2>&1

# 5. Convert the final time to VTK: internal mesh only (-no-boundary), XML
#    .vtu (inline base64, Float32), cell and point data for U, p, p_rgh,
#    alpha.water. -poly-decomp would split polyhedra (there are none here).
foamToVTK -latestTime -poly-decomp -no-boundary > log.foamToVTK 2>&1

# 6. Copy the internal field next to this script.
vtu=(VTK/*/internal.vtu)
if [[ ${#vtu[@]} -ne 1 || ! -f "${vtu[0]}" ]]; then
    echo "make.sh: expected one VTK/*/internal.vtu, got: ${vtu[*]}" >&2
    exit 1
fi
cp "${vtu[0]}" "$HERE/internal.vtu"
echo "make.sh: wrote $HERE/internal.vtu ($(stat -c %s "$HERE/internal.vtu") bytes)"

# 7. Optional check (needs numpy): stagnation pressure, film, plate force.
if python3 -c 'import numpy' 2>/dev/null; then
    python3 "$HERE/check.py" "$HERE/internal.vtu" "$RUN_DIR"
fi
