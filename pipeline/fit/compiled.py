"""CasADi functions compiled to C once per machine and cached on disk (as numba's `cache=True`).

The fit's heavy pieces (the chain's equations of motion as a residual, the ground force) are small
SX functions of the state AND the segment parameters, so one compiled library serves every subject,
trial and time grid. `compiled(fn, n_const)` generates C for `fn` and its Jacobian with respect to
every input but the last `n_const` (the parameters: their Jacobian blocks are structurally zero, the
NLP never differentiates by them), names the library by the SHA-256 of the generated source
(so a changed equation is a new file and a stale library can never be loaded), compiles it with the
machine's C compiler on first use and loads it with `casadi.external`. Concurrent processes may
compile the same library at once: each writes its own temporary file and renames it into place.

Cache folder: `$GAITLAB_CASADI_CACHE`, else `$XDG_CACHE_HOME/gaitlab/casadi` (~/.cache/...), else
a folder in the system's temporary directory. Compiler: `$CC`, else gcc.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from gaitlab.pipeline.errors import GaitlabError

CFLAGS = ("-O1", "-fPIC", "-shared")


def cache_folder() -> Path:
    """The folder holding the compiled libraries (created if missing)."""
    override = os.environ.get("GAITLAB_CASADI_CACHE")
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "gaitlab" / "casadi"
    for folder in (
        [Path(override)]
        if override
        else [base, Path(tempfile.gettempdir()) / f"gaitlab-casadi-{os.getuid()}"]
    ):
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            if override:
                raise GaitlabError(
                    f"GAITLAB_CASADI_CACHE={override} cannot be created ({error}); point it at "
                    "a writable folder"
                ) from error
            continue
        if os.access(folder, os.W_OK):
            return folder
    raise GaitlabError("no writable folder for the fit's compiled equations; set GAITLAB_CASADI_CACHE")


def jacobian_function(fn: ca.Function, n_const: int) -> ca.Function:
    """`jac_<name>` in CasADi's convention (inputs: fn's inputs and a dummy per output; outputs:
    ∂out_i/∂in_j for every pair), the last `n_const` inputs' blocks structurally zero."""
    ins = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs = fn.call(ins)
    dummies = [ca.SX.sym(f"out_{fn.name_out(i)}", fn.sparsity_out(i)) for i in range(fn.n_out())]
    blocks, names = [], []
    for i, out in enumerate(outs):
        for j, x in enumerate(ins):
            if j < fn.n_in() - n_const:
                blocks.append(ca.jacobian(out, x))
            else:
                blocks.append(ca.SX(out.numel(), x.numel()))
            names.append(f"jac_{fn.name_out(i)}_{fn.name_in(j)}")
    in_names = [fn.name_in(i) for i in range(fn.n_in())] + [
        f"out_{fn.name_out(i)}" for i in range(fn.n_out())
    ]
    return ca.Function(f"jac_{fn.name()}", ins + dummies, blocks, in_names, names)


def _compiler() -> str:
    cc = os.environ.get("CC") or "gcc"
    if shutil.which(cc) is None:
        raise GaitlabError(
            f"the fit compiles its equations with a C compiler and {cc!r} is not installed; "
            "install gcc (or set CC)"
        )
    return cc


def _build(source: str, target: Path) -> None:
    cc = _compiler()
    fd, tmp_c = tempfile.mkstemp(suffix=".c", dir=target.parent)
    tmp_so = tmp_c[:-2] + ".so"
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(source)
        done = subprocess.run(
            [cc, *CFLAGS, tmp_c, "-o", tmp_so, "-lm"], capture_output=True, text=True, check=False
        )
        if done.returncode != 0:
            raise RuntimeError(f"{cc} failed on the generated fit equations: {done.stderr[-2000:]}")
        os.replace(tmp_so, target)
    finally:
        for leftover in (tmp_c, tmp_so):
            if os.path.exists(leftover):
                os.unlink(leftover)


@functools.cache
def _load(name: str, path: str) -> ca.Function:
    return ca.external(name, path)


def compiled(fn: ca.Function, n_const: int = 1) -> ca.Function:
    """`fn` (an SX function) as a compiled external with its Jacobian (see the module docstring)."""
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    gen.add(fn)
    gen.add(jacobian_function(fn, n_const))
    source = gen.dump()
    key = hashlib.sha256("\n".join([ca.CasadiMeta.version(), " ".join(CFLAGS), source]).encode()).hexdigest()[
        :20
    ]
    target = cache_folder() / f"{fn.name()}_{key}.so"
    if not target.exists():
        _build(source, target)
    return _load(fn.name(), str(target))
