"""The ``goat-*`` tools as console scripts: each calls the tool's function in the extension module
(``goat_cli::run``, the same code as the binaries), with the same output and exit codes.

``pip install ./python`` puts ``goat-synth``, ``goat-inspect``, ... on ``PATH``; no Rust toolchain
and no separate binaries are needed. ``goat-occgen flip`` needs ONNX Runtime: the ``onnx`` extra
(``pip install './python[onnx]'``, Python 3.11 and later) installs the ``onnxruntime`` wheel,
found as this interpreter's package; the bundled model ships inside this package.
"""

import os as _os
import signal as _signal
import sys as _sys

from . import _native


def _run(name):
    # The tool runs in this process: Ctrl-C must stop it as it stops the binary (Python's own
    # handler would only set a flag that Rust never reads). An inherited "ignore" (a background
    # job, nohup) is kept, as the binary keeps it.
    if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
        _signal.signal(_signal.SIGINT, _signal.SIG_DFL)
    # The last place the runtime is looked for (after --ort-lib, ORT_DYLIB_PATH and .ort/,
    # docs/tools/goat-occgen.md) is the onnxruntime package of this interpreter, not of
    # whichever python3 is on PATH.
    _os.environ.setdefault("GOAT_PYTHON", _sys.executable)
    model = _os.path.join(_os.path.dirname(__file__), "models", "goat-matcher.onnx")
    if not _os.environ.get("GOAT_DEFAULT_MODEL") and _os.path.isfile(model):
        _os.environ["GOAT_DEFAULT_MODEL"] = model
    _sys.stdout.flush()
    _sys.stderr.flush()
    _sys.exit(_native.run_tool(name, [name] + _sys.argv[1:]))


def goat_augment():
    """``goat-augment``."""
    _run("goat-augment")


def goat_eval():
    """``goat-eval``."""
    _run("goat-eval")


def goat_inspect():
    """``goat-inspect``."""
    _run("goat-inspect")


def goat_manifest():
    """``goat-manifest``."""
    _run("goat-manifest")


def goat_occgen():
    """``goat-occgen``."""
    _run("goat-occgen")


def goat_shards():
    """``goat-shards``."""
    _run("goat-shards")


def goat_synth():
    """``goat-synth``."""
    _run("goat-synth")


def goat_validate():
    """``goat-validate``."""
    _run("goat-validate")
