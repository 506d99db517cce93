#!/usr/bin/env bash
# The whole test suite: formatting, lints, docs, unit, integration, conformance and doc tests.
# Conformance tests read ../shared/data (or $GOAT_SHARED_DATA); with CI=true its absence fails.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy --all-targets -- -D warnings"
cargo clippy --all-targets --quiet -- -D warnings
echo "== cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --quiet
echo "== Python packages for the WebDataset read-back test (into target/pydeps)"
if ! PYTHONPATH=target/pydeps python3 -c "import webdataset, numpy, PIL" 2>/dev/null; then
  python3 -m pip install --quiet --disable-pip-version-check --target target/pydeps webdataset numpy pillow
fi
echo "== cargo test"
cargo test --all-features
