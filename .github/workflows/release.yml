# Release: wheels for Linux (x86_64, aarch64; manylinux2014), macOS (arm64) and Windows (x86_64), the sdist, the
# docs site on GitHub Pages, and the upload to PyPI on a version tag. The wheels are abi3 (CPython >= 3.10), so one
# wheel per platform serves every Python version.
#
# What could not be run where this file was written (a 2-core Linux x86_64 machine without these runners): every
# job of this workflow as a whole. Run there: `make wheel` (a manylinux_2_34 wheel; `auditwheel show` accepts
# it), `make wheel-check` (that wheel in a fresh virtualenv without cargo), `make docs`, and the portable lane
# path with SIMD capped at the baseline (env-core/tests/portable_lanes.rs and determinism.rs on x86). Not run:
# the manylinux2014 container build, any aarch64, macOS or Windows build, the native aarch64 tests, the Pages
# deployment and the PyPI upload.
name: release

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions:
  contents: read

env:
  # The crates build with the toolchain that rust-toolchain.toml pins (1.95).
  CARGO_TERM_COLOR: always

jobs:
  linux:
    strategy:
      matrix:
        include:
          - runner: ubuntu-24.04
            target: x86_64
          - runner: ubuntu-24.04-arm
            target: aarch64
    runs-on: ${{ matrix.runner }}
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build the wheel (manylinux2014 container)
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          manylinux: "2014"
          args: --release --locked -m py-bindings/Cargo.toml --out dist
      - name: The wheel in a fresh virtualenv without cargo (env suites and an example)
        run: bash tests/wheel_check.sh dist tests/test_envs.py tests/test_vector.py tests/test_validation.py tests/test_gym_vectorisers.py tests/test_episode_length.py
      - name: The lane engine on this CPU (native aarch64 has no AVX; every level must give the same bits)
        run: cargo test --release --locked -p quadgym-env-core --test determinism --test portable_lanes --test golden_trajectories
      - uses: actions/upload-artifact@v4
        with:
          name: wheel-linux-${{ matrix.target }}
          path: dist

  macos:
    runs-on: macos-14
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build the wheel (arm64)
        uses: PyO3/maturin-action@v1
        with:
          target: aarch64
          args: --release --locked -m py-bindings/Cargo.toml --out dist
      - name: The wheel in a fresh virtualenv
        run: bash tests/wheel_check.sh dist tests/test_envs.py tests/test_vector.py
      - uses: actions/upload-artifact@v4
        with:
          name: wheel-macos-arm64
          path: dist

  windows:
    runs-on: windows-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build the wheel (x86_64)
        uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --locked -m py-bindings/Cargo.toml --out dist
      - name: Install and import the wheel
        shell: bash
        run: |
          python -m pip install dist/*.whl pytest hypothesis cloudpickle
          python -c "import gymnasium as gym, quadgym; env = gym.make('quadgym/Hover-v0'); env.reset(seed=0); print(quadgym.__version__)"
          python -m pytest -c py-bindings/pyproject.toml --rootdir . -p no:cacheprovider -q tests/test_envs.py
      - uses: actions/upload-artifact@v4
        with:
          name: wheel-windows-x86_64
          path: dist

  sdist:
    runs-on: ubuntu-24.04
    steps:
      - uses: actions/checkout@v4
      - name: Build the sdist
        uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: -m py-bindings/Cargo.toml --out dist
      - uses: actions/upload-artifact@v4
        with:
          name: sdist
          path: dist

  docs:
    runs-on: ubuntu-24.04
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build the docs site (strict) and the crates' rustdoc
        run: make docs
      - uses: actions/upload-pages-artifact@v3
        with:
          path: docs/_build/html

  deploy-docs:
    if: startsWith(github.ref, 'refs/tags/v')
    needs: docs
    runs-on: ubuntu-24.04
    permissions:
      pages: write
      id-token: write
    environment:
      name: github-pages
      url: ${{ steps.deployment.outputs.page_url }}
    steps:
      - id: deployment
        uses: actions/deploy-pages@v4

  publish:
    if: startsWith(github.ref, 'refs/tags/v')
    needs: [linux, macos, windows, sdist]
    runs-on: ubuntu-24.04
    environment: pypi
    permissions:
      # PyPI's trusted publishing: no token is stored in the repository.
      id-token: write
    steps:
      - uses: actions/download-artifact@v4
        with:
          path: dist
          merge-multiple: true
      - uses: pypa/gh-action-pypi-publish@release/v1
        with:
          packages-dir: dist
