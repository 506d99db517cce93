"""The ``goat-*`` tools as console scripts: each calls the tool's function in the extension module
(``goat_cli::run``, the same code as the binaries), with the same output and exit codes.

``pip install ./python`` puts ``goat-synth``, ``goat-inspect``, ... on ``PATH``; no Rust toolchain
and no separate binaries are needed. ``goat-occgen flip`` needs ONNX Runtime: the ``onnx`` extra
(``pip install './python[onnx]'``) installs the ``onnxruntime`` wheel, found here without
``ORT_DYLIB_PATH``; the bundled model ships inside this package.
"""

import glob as _glob
import os as _os
import signal as _signal
import sys as _sys

from . import _native


def _onnxruntime_library():
    """The ONNX Runtime library of an installed ``onnxruntime`` wheel, or None."""
    try:
        import importlib.util

        spec = importlib.util.find_spec("onnxruntime")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    for root in spec.submodule_search_locations:
        found = sorted(_glob.glob(_os.path.join(root, "capi", "libonnxruntime.so*")))
        found += sorted(_glob.glob(_os.path.join(root, "capi", "libonnxruntime*.dylib")))
        found += sorted(_glob.glob(_os.path.join(root, "capi", "onnxruntime.dll")))
        if found:
            return found[0]
    return None


def _run(name):
    # The tool runs in this process: Ctrl-C must stop it as it stops the binary (Python's own
    # handler would only set a flag that Rust never reads).
    _signal.signal(_signal.SIGINT, _signal.SIG_DFL)
    if "ORT_DYLIB_PATH" not in _os.environ:
        lib = _onnxruntime_library()
        if lib:
            _os.environ["ORT_DYLIB_PATH"] = lib
    model = _os.path.join(_os.path.dirname(__file__), "models", "goat-matcher.onnx")
    if "GOAT_DEFAULT_MODEL" not in _os.environ and _os.path.isfile(model):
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
