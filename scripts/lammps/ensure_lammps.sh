#!/usr/bin/env bash
# Make sure a LAMMPS executable is available and print its path (last line).
# Debian 12 packages LAMMPS stable_29Sep2021_update2 as `lammps`
# (20220106.git7586adbb6a); its executable is `lmp` (an Open MPI build with the
# GRANULAR package). Installs it non-interactively when missing (needs root
# and apt), so the scripts work on a fresh machine.
set -euo pipefail
find_lmp() {
    for b in lmp lmp_serial lmp_stable lmp_mpi; do
        if command -v "$b" >/dev/null 2>&1; then command -v "$b"; return 0; fi
    done
    return 1
}
if ! find_lmp >/dev/null; then
    echo "LAMMPS not found: installing the Debian package 'lammps'" >&2
    export DEBIAN_FRONTEND=noninteractive
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq >&2
    $SUDO apt-get install -y -qq lammps >&2
fi
find_lmp
