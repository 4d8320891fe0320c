#!/usr/bin/env bash
# Install the reference tools for the interop tests, in a Python venv in .venv:
# - the PyPI package `lcm` (Python bindings plus liblcm, lcm-gen, lcm-logger, lcm-logplayer)
#   for the interop tests of ground/lcm;
# - the F Prime ground system, PyPI `fprime-gds` (fprime-gds, fprime-cli, the pytest plugin
#   fprime_test_api) for the GDS tests of the test bed (testbed/tests/gds.rs).
# Idempotent: when the venv already has them, this only checks.
set -euo pipefail
cd "$(dirname "$0")/.."

LCM_VERSION="${LCM_VERSION:-1.5.3}"
FPRIME_GDS_VERSION="${FPRIME_GDS_VERSION:-4.4.1}"
VENV=.venv

# The wheel's native tools (lcm-logger, lcm-logplayer, liblcm) link the system GLib.
if ! ldconfig -p 2>/dev/null | grep -q 'libglib-2.0.so.0'; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libglib2.0-0
fi

have_ref() {
    [ -x "$VENV/bin/python" ] &&
        "$VENV/bin/python" -c 'import lcm' >/dev/null 2>&1 &&
        [ -x "$VENV/bin/lcm-gen" ] && [ -x "$VENV/bin/lcm-logger" ] && [ -x "$VENV/bin/lcm-logplayer" ]
}

have_gds() {
    [ -x "$VENV/bin/fprime-gds" ] && [ -x "$VENV/bin/fprime-cli" ] &&
        [ "$("$VENV/bin/python" -c 'import importlib.metadata as m; print(m.version("fprime-gds"))' 2>/dev/null)" = "$FPRIME_GDS_VERSION" ]
}

if have_ref && have_gds; then
    echo "setup-interop: reference LCM present in $VENV ($("$VENV/bin/python" -c 'import importlib.metadata as m; print(m.version("lcm"))')), fprime-gds $FPRIME_GDS_VERSION"
    exit 0
fi

if ! python3 -m venv --help >/dev/null 2>&1 || ! python3 -c 'import ensurepip' >/dev/null 2>&1; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv
fi
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "lcm==$LCM_VERSION" "fprime-gds==$FPRIME_GDS_VERSION"

if ! have_ref; then
    echo "setup-interop: the lcm package installed but lcm-gen / lcm-logger / lcm-logplayer are missing from $VENV/bin" >&2
    ls "$VENV/bin" >&2
    exit 1
fi
if ! have_gds; then
    echo "setup-interop: fprime-gds $FPRIME_GDS_VERSION did not install fprime-gds / fprime-cli into $VENV/bin" >&2
    exit 1
fi
echo "setup-interop: installed reference LCM $LCM_VERSION and fprime-gds $FPRIME_GDS_VERSION into $VENV"
