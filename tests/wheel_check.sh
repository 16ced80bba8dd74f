#!/usr/bin/env bash
# The wheel as a user gets it: installed from dist/ into a fresh virtualenv whose PATH holds no cargo and no
# rustc, then the env suites and one example run against the installed package (not the checkout's sources).
#   bash tests/wheel_check.sh [DIST] [SUITES...]        (`make wheel-check` builds the wheel first)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dist=${1:-$root/dist}
shift || true
suites=("$@")
wheel=$(ls "$dist"/quadgym-*.whl 2>/dev/null | head -1)
if [ -z "$wheel" ]; then
    echo "wheel_check: no quadgym wheel in $dist (run make wheel)" >&2
    exit 2
fi
# The glibc floor: RHEL 9 and Rocky 9 (glibc 2.34) must be able to install it. A newer symbol version raises the
# tag (glibc 2.35's hypotf did once; py-bindings/src/lib.rs defines its own).
if [[ "$(basename "$wheel")" =~ manylinux_2_([0-9]+)_ ]] && [ "${BASH_REMATCH[1]}" -gt 34 ]; then
    echo "wheel_check: $(basename "$wheel") needs glibc 2.${BASH_REMATCH[1]}; the floor is 2.34" \
        "(objdump -T on _core.abi3.so lists the symbols of newer GLIBC versions)" >&2
    exit 1
fi
python=$(python3 -c 'import sys; print(sys.executable)')
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$python" -m venv "$tmp/venv"
export PATH="$tmp/venv/bin:/usr/bin:/bin"
export VIRTUAL_ENV="$tmp/venv"
unset CARGO_HOME RUSTUP_HOME CARGO_TARGET_DIR PYTHONPATH
for tool in cargo rustc; do
    if command -v "$tool" >/dev/null; then
        echo "wheel_check: $tool is on PATH ($(command -v "$tool")); the check needs a PATH without it" >&2
        exit 2
    fi
done
python -m pip install --quiet --upgrade pip
# Timed in Python: `date +%s.%N` is not portable (macOS).
python - "$wheel" <<'PY'
import os, subprocess, sys, time
wheel = sys.argv[1]
start = time.perf_counter()
subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", wheel], check=True)
print(f"wheel_check: pip install {os.path.basename(wheel)} took {time.perf_counter() - start:.1f} s "
      f"({os.path.getsize(wheel) / 2**20:.1f} MiB)")
PY
python -m pip install --quiet "pytest>=8" "hypothesis>=6.100" "cloudpickle>=3"
cd "$tmp"
where=$(python -c 'import quadgym; print(quadgym.__file__)')
case "$where" in
    "$tmp"/venv/*) echo "wheel_check: quadgym $(python -c 'import quadgym; print(quadgym.__version__)') from $where" ;;
    *) echo "wheel_check: quadgym was imported from $where, not from the fresh virtualenv" >&2; exit 1 ;;
esac
cd "$root"
python -m pytest -c py-bindings/pyproject.toml --rootdir . -p no:cacheprovider -q \
    "${suites[@]}" tests/test_examples.py::test_record_and_view
