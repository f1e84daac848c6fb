"""Compiled model functions: C code generation, the system compiler, an on-disk cache.

CasADi's virtual machine evaluates an SX function one instruction at a time;
for the simulator's right-hand side that is the bottleneck.  This module
writes the equations of motion to C (:class:`casadi.CodeGenerator`), compiles
them with the system C compiler and loads them back (:func:`casadi.external`).

:func:`simulation_functions` builds ``ode_sim(x, u)`` (``M(q) qdd = f`` by an
unpivoted LDL^T solve) and its Newton-iteration Jacobian for implicit
integrators, with the stiffness and damping frozen at rest: exact enough for
Newton to converge, and compiled in seconds instead of minutes.  Do not take
sensitivities through ``ode_sim``; the model's SX functions are exact.
:func:`compile_functions` compiles any set of CasADi functions the same way
(the optimiser's stage functions).  Libraries are cached in :func:`cache_dir`
under a SHA-256 of the expressions, CasADi version, compiler and flags;
writes are atomic, so processes may share the cache.  The docs' simulation
guide describes the switches (``compile=``, ``FLEXMANIP_NO_COMPILE``, ``CC``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np

from ._symbolic import ldl_apply, ldl_factor
from .interface import ManipulatorModel

__all__ = [
    "CompiledModel",
    "CompilationWarning",
    "cache_dir",
    "clear_cache",
    "compile_model",
    "compile_enabled",
    "find_compiler",
    "simulation_functions",
    "compile_pays",
    "compile_for_run",
    "CompiledFunctions",
    "compile_functions",
    "try_compile_functions",
]

#: bump when the generated functions change meaning (invalidates the cache)
FORMAT_VERSION = "3"
#: default compiler flags; -O1 compiles ~30 % faster than -O2 for this
#: straight-line code and runs as fast (benchmarks/build_model.py)
DEFAULT_FLAGS: tuple[str, ...] = ("-O1",)
#: ``compile="auto"`` compiles a model only up to this many ``ode`` instructions (the
#: paper arm with 2 elements per link has ~9k and compiles in ~3 s; 4 elements ~26k, ~20 s);
#: bigger models are used compiled only if already cached (or with ``compile=True``)
AUTO_MAX_INSTRUCTIONS = 15000
#: a bigger model is compiled anyway by a simulation whose ``duration * omega_max`` exceeds this
#: (:func:`compile_pays`): CVODES's step follows the highest mode (~2.5 omega_max steps per second,
#: ~4e-9 s per instruction and step in the VM), compiling costs ~1.7e-4 s per instruction, so the
#: instruction count cancels and compiling pays after 1.7e4 / omega_max seconds simulated
COMPILE_BREAK_EVEN = 1.7e4
_SUFFIX = ".dll" if sys.platform == "win32" else ".so"


class CompilationWarning(UserWarning):
    """Compiled model functions are unavailable; CasADi's VM is used instead."""


@dataclass
class CompiledModel:
    """Compiled simulation functions of one model.

    Attributes
    ----------
    ode : casadi.Function
        External ``ode_sim(x, u) -> xdot`` (values exact; its Jacobian is the
        Newton approximation described in :mod:`flexmanip.codegen`).
    library : pathlib.Path
        The shared library.
    key : str
        Cache key (hex SHA-256).
    from_cache : bool
        True if the library was found in the cache (no compilation).
    seconds : float
        Wall time to generate + compile (or only to load, from the cache).
    compiler : str
        Compiler used (or that would have been used, from the cache).
    """

    ode: ca.Function
    library: Path
    key: str
    from_cache: bool
    seconds: float
    compiler: str


def _mx_dae(ode: ca.Function, dae: dict, u: "ca.SX") -> dict:
    keys = [k for k in ("x", "t", "p", "u") if k in dae]
    u_fun = ca.Function("u_of_t", [dae[k] for k in keys], [u])
    mx = {k: ca.MX.sym(k, dae[k].sparsity()) for k in keys}
    out = dict(mx)
    out["ode"] = ode(mx["x"], u_fun(*[mx[k] for k in keys]))
    return out


def simulation_ode(model: ManipulatorModel) -> ca.Function:
    """The right-hand side the simulator integrates with CVODES.

    The compiled ``ode_sim`` when the model has one (:attr:`FlexibleManipulator.compiled`),
    else the same MX function evaluated in CasADi's VM, with the Newton
    Jacobian attached as its ``custom_jacobian`` (~3x faster than letting
    CVODES differentiate ``model.ode`` exactly; see benchmarks/sim_paper.py).
    Values are exact either way; derivatives are the Newton approximation,
    so do not take sensitivities through it.
    """
    comp = model.compiled
    if comp is not None:
        return comp.ode
    return model.cache.get("codegen.ode_sim_vm", lambda: _vm_simulation_ode(model))


def _vm_simulation_ode(model: ManipulatorModel) -> ca.Function:
    """``ode_sim`` in CasADi's VM with the Newton Jacobian as its custom Jacobian."""
    ode, jac = simulation_functions(model)
    X, U = ca.MX.sym("x", model.nx), ca.MX.sym("u", model.nu)
    return ca.Function("ode_sim", [X, U], [ode(X, U)], ["x", "u"], ["xdot"],
                       # jac_penalty 0: always use the full (custom) Jacobian, never AD sweeps through ode
                       {"custom_jacobian": jac, "jac_penalty": 0})


def simulation_dae(model: ManipulatorModel, dae: dict, u: "ca.SX") -> dict:
    """Rewrite an SX CVODES problem ``{"x", "t", ["p"], ["u"], "ode": model.ode(x, u)}`` to MX on
    :func:`simulation_ode` (same inputs; ``u`` is the torque expression used in it)."""
    return _mx_dae(simulation_ode(model), dae, u)


# ----------------------------------------------------------------------------
# environment
# ----------------------------------------------------------------------------
def cache_dir() -> Path:
    """Directory of the compiled-library cache (created on demand).

    ``$FLEXMANIP_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/flexmanip``, else
    ``~/.cache/flexmanip``.
    """
    env = os.environ.get("FLEXMANIP_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "flexmanip"


def clear_cache(directory: "str | os.PathLike | None" = None) -> int:
    """Delete cached libraries; returns how many files were removed."""
    d = Path(directory) if directory is not None else cache_dir()
    n = 0
    if d.is_dir():
        for f in d.glob("flexmanip_*" + _SUFFIX):
            f.unlink(missing_ok=True)
            n += 1
    return n


def find_compiler() -> str | None:
    """Path of the C compiler to use, or None.

    ``$CC`` if set (looked up on ``PATH`` if not a path), else the first of
    ``gcc``, ``cc``, ``clang`` found on ``PATH``.
    """
    cc = os.environ.get("CC")
    if cc:
        exe = cc.split()[0]
        return shutil.which(exe)
    for name in ("gcc", "cc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def compile_enabled(switch: "bool | str" = "auto") -> bool:
    """Whether compilation is requested by ``switch`` and the environment.

    Parameters
    ----------
    switch : {True, False, "auto"}
        The model's ``compile`` argument.

    Raises
    ------
    ValueError
        If ``switch`` is not True, False or "auto".
    """
    if switch not in (True, False, "auto") or isinstance(switch, (int, float)) and not isinstance(switch, bool):
        raise ValueError(f"compile must be True, False or 'auto', got {switch!r}")
    if os.environ.get("FLEXMANIP_NO_COMPILE", "").strip() not in ("", "0"):
        return False
    return switch is not False


# ----------------------------------------------------------------------------
# the functions that are compiled
# ----------------------------------------------------------------------------
def simulation_functions(model: ManipulatorModel) -> tuple[ca.Function, ca.Function]:
    """Functions ``ode_sim`` and its Newton Jacobian ``jac_ode_sim``.

    See the module docstring for what they compute.  Both are MX Functions
    that call one SX Function ``mass_force(x, u) -> (M, f)`` (common
    subexpressions eliminated) and small SX LDL^T solvers, so the generated
    C code holds the expensive part once.  They run in the VM too;
    :func:`compile_model` turns them into C.
    """
    s = model.symbols()
    q, qd, u, x = s["q"], s["qd"], s["u"], s["x"]
    nq, nu, nx = model.nq, model.nu, model.nx
    M_cse, f_cse = ca.cse([s["M"], s["f"]])
    mass_force = ca.Function("mass_force", [x, u], [M_cse, f_cse], ["x", "u"], ["M", "f"])
    # LDL^T factorisation and one-column solve as small SX functions; the Jacobian maps the
    # solve over its columns (a loop in C: writing out all 2 nq + nu columns made the C code
    # as big as M and f together and doubled the compile time)
    Ms = ca.SX.sym("M", nq, nq)
    Ls, Ds = ldl_factor(Ms)
    factor = ca.Function("ldl_factor", [Ms], [Ls, Ds])
    Lsym = ca.SX.sym("L", Ls.sparsity())
    Dsym, bs = ca.SX.sym("D", nq), ca.SX.sym("b", nq)
    solve = ca.Function("ldl_solve", [Lsym, Dsym, bs], [ldl_apply(Lsym, Dsym, bs)])

    # stiffness and damping frozen at the origin (numbers, not expressions)
    jf = ca.Function("jf", [x, u], [ca.jacobian(s["f"], q), ca.jacobian(s["f"], qd)])
    Kq, Cq = (np.asarray(v) for v in jf(np.zeros(nx), np.zeros(nu)))
    rhs = ca.DM(np.hstack([Kq, Cq, model.input_matrix]))     # df/dq, df/dqd, df/du

    X = ca.MX.sym("x", nx)
    U = ca.MX.sym("u", nu)
    out = ca.MX.sym("out_xdot", nx, 1)
    M, f = mass_force(X, U)
    Lf, Df = factor(M)
    ode = ca.Function("ode_sim", [X, U], [ca.vertcat(X[nq:], solve(Lf, Df, f))], ["x", "u"], ["xdot"])
    A = solve.map(2 * nq + nu)(Lf, Df, rhs)
    jx = ca.vertcat(ca.horzcat(ca.MX(nq, nq), ca.MX.eye(nq)), A[:, : 2 * nq])
    ju = ca.vertcat(ca.MX(nq, nu), A[:, 2 * nq:])
    jac = ca.Function("jac_ode_sim", [X, U, out], [jx, ju],
                      ["x", "u", "out_xdot"], ["jac_xdot_x", "jac_xdot_u"])
    return ode, jac


def model_key(model: ManipulatorModel, compiler: str, flags: Sequence[str]) -> str:
    """Cache key: SHA-256 of the model expressions, CasADi version, compiler and flags."""
    h = hashlib.sha256()
    for part in (FORMAT_VERSION, ca.__version__, compiler, " ".join(flags)):
        h.update(part.encode())
        h.update(b"\0")
    # M(q) and f(x, u) determine everything that is compiled
    h.update(model.mass_matrix.serialize().encode())
    h.update(model.force.serialize().encode())
    return h.hexdigest()[:32]


# ----------------------------------------------------------------------------
# compile / load
# ----------------------------------------------------------------------------
def _toolchain(directory: "str | os.PathLike | None", flags: Sequence[str] | None) -> tuple:
    """(compiler or None, flags, cache directory) for a compilation."""
    return (find_compiler(), tuple(DEFAULT_FLAGS if flags is None else flags),
            Path(directory) if directory is not None else cache_dir())


def compile_model(
    model: ManipulatorModel,
    *,
    directory: "str | os.PathLike | None" = None,
    flags: Sequence[str] | None = None,
    force: bool = False,
) -> CompiledModel:
    """Compile (or load from the cache) the simulation functions of ``model``.

    Parameters
    ----------
    model : FlexibleManipulator
    directory : path, optional
        Cache directory (default :func:`cache_dir`).
    flags : sequence of str, optional
        Compiler flags (default ``("-O1",)``); ``-shared -fPIC`` are added.
    force : bool
        Recompile even if the library is cached.

    Returns
    -------
    CompiledModel

    Raises
    ------
    RuntimeError
        If no C compiler is found or compilation fails (the message says why).
    """
    start = time.perf_counter()
    compiler, flags, d = _toolchain(directory, flags)
    if compiler is None:
        raise RuntimeError("no C compiler found (set CC, or install gcc/clang)")
    key = model_key(model, compiler, flags)
    lib = d / f"flexmanip_{key}{_SUFFIX}"
    from_cache = lib.is_file() and not force
    if not from_cache:
        d.mkdir(parents=True, exist_ok=True)
        ode, jac = simulation_functions(model)
        with tempfile.TemporaryDirectory(dir=d, prefix=".build_") as tmp:
            src = Path(tmp) / f"flexmanip_{key}.c"
            cg = ca.CodeGenerator(src.name, {"with_header": False})
            cg.add(ode)
            cg.add(jac)
            cg.generate(str(tmp) + os.sep)
            tmp_lib = Path(tmp) / lib.name
            cmd = [compiler, *flags, "-shared", "-fPIC", str(src), "-o", str(tmp_lib), "-lm"]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0 or not tmp_lib.is_file():
                raise RuntimeError(f"compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
            os.replace(tmp_lib, lib)             # atomic: concurrent processes see all or nothing
    ode_ext = ca.external("ode_sim", str(lib))
    return CompiledModel(ode_ext, lib, key, from_cache, time.perf_counter() - start, compiler)


@dataclass
class CompiledFunctions:
    """Compiled versions of a set of CasADi Functions (:func:`compile_functions`).

    Attributes
    ----------
    functions : dict of str to casadi.Function
        The external functions, by name (values only: no derivatives).
    library, key, from_cache, seconds, compiler
        As in :class:`CompiledModel`.
    """

    functions: dict
    library: Path
    key: str
    from_cache: bool
    seconds: float
    compiler: str


def functions_key(functions: Sequence[ca.Function], compiler: str, flags: Sequence[str]) -> str:
    """Cache key of :func:`compile_functions`: SHA-256 of the serialised functions, CasADi version, compiler, flags."""
    h = hashlib.sha256()
    for part in (FORMAT_VERSION, "functions", ca.__version__, compiler, " ".join(flags)):
        h.update(part.encode())
        h.update(b"\0")
    for f in functions:
        h.update(f.name().encode())
        h.update(f.serialize().encode())
    return h.hexdigest()[:32]


def compile_functions(
    functions: Sequence[ca.Function],
    *,
    directory: "str | os.PathLike | None" = None,
    flags: Sequence[str] | None = None,
    force: bool = False,
    cached_only: bool = False,
) -> "CompiledFunctions | None":
    """Compile (or load from the cache) ``functions`` into one shared library.

    Each function is written to its own C file; the files are compiled in
    parallel (the biggest dominates: the optimiser's stage Hessian, ~50k
    instructions, takes ~7 s at ``-O1``) and linked.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Functions with distinct names (the names of the loaded externals).
    directory, flags, force
        As in :func:`compile_model`.
    cached_only : bool
        Only load a cached library; None if there is none (nothing compiled).

    Returns
    -------
    CompiledFunctions or None

    Raises
    ------
    RuntimeError
        If no C compiler is found or compilation fails.
    """
    start = time.perf_counter()
    functions = list(functions)
    names = [f.name() for f in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"compile_functions: function names must be distinct, got {names}")
    compiler, flags, d = _toolchain(directory, flags)
    if compiler is None:
        if cached_only:
            return None
        raise RuntimeError("no C compiler found (set CC, or install gcc/clang)")
    key = functions_key(functions, compiler, flags)
    lib = d / f"flexmanip_{key}{_SUFFIX}"
    from_cache = lib.is_file() and not force
    if not from_cache:
        if cached_only:
            return None
        d.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=d, prefix=".build_") as tmp:
            units = []
            for i, f in enumerate(functions):
                src = Path(tmp) / f"fn{i}.c"
                cg = ca.CodeGenerator(src.name, {"with_header": False})
                cg.add(f)
                cg.generate(str(tmp) + os.sep)
                units.append((src, flags))
            link_shared_library(compiler, units, lib, Path(tmp))
    loaded = {name: ca.external(name, str(lib)) for name in names}
    return CompiledFunctions(loaded, lib, key, from_cache, time.perf_counter() - start, compiler)


def link_shared_library(compiler: str, units: Sequence[tuple[Path, Sequence[str]]], lib: Path, tmp: Path) -> None:
    """Compile C ``units`` (``(source, flags)``) in parallel into objects in ``tmp`` and link them to ``lib``.

    The library is linked in ``tmp`` and moved to ``lib`` atomically: concurrent processes see all or
    nothing.

    Raises
    ------
    RuntimeError
        If a unit does not compile or the objects do not link (with the command and the compiler's output).
    """
    procs = []
    for src, unit_flags in units:
        obj = tmp / f"{Path(src).stem}.o"
        cmd = [compiler, *unit_flags, "-fPIC", "-c", str(src), "-o", str(obj)]
        procs.append((cmd, obj, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    for cmd, _, proc in procs:
        _, err = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(f"compilation failed ({' '.join(cmd)}):\n{err[-2000:]}")
    tmp_lib = tmp / lib.name
    cmd = [compiler, "-shared", *[str(obj) for _, obj, _ in procs], "-o", str(tmp_lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or not tmp_lib.is_file():
        raise RuntimeError(f"linking failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
    os.replace(tmp_lib, lib)


def try_compile_functions(
    functions: Sequence[ca.Function],
    *,
    directory: "str | os.PathLike | None" = None,
    flags: Sequence[str] | None = None,
    force: bool = False,
    cached_only: bool = False,
) -> "CompiledFunctions | None":
    """:func:`compile_functions`, or None with a :class:`CompilationWarning` if that fails.

    Parameters
    ----------
    functions, directory, flags, force, cached_only
        As in :func:`compile_functions`.

    Returns
    -------
    CompiledFunctions or None
        None without a warning when compilation is switched off
        (``FLEXMANIP_NO_COMPILE=1``) or, with ``cached_only=True``, when
        nothing is cached.
    """
    if not compile_enabled("auto"):
        return None
    try:
        return compile_functions(functions, directory=directory, flags=flags, force=force, cached_only=cached_only)
    except Exception as exc:  # noqa: BLE001 - any failure means: use the VM
        warnings.warn(f"flexmanip: compiled functions unavailable ({exc}); using CasADi's VM (slower). "
                      f"Set FLEXMANIP_NO_COMPILE=1 to silence.", CompilationWarning, stacklevel=3)
        return None


def highest_frequency_estimate(model: ManipulatorModel) -> float:
    """Rough highest beam frequency [rad/s]: ``45 sqrt(EI / rho) (n / L)^2`` over the links.

    The highest mode of a Hermite-cubic element of length ``l`` is near
    ``45 sqrt(EI / rho) / l^2`` (paper arm: 9.7e3 rad/s exact vs 9.9e3; 8 el/link
    1.8e5 vs 1.6e5); cheap, no eigenvalue problem.  0 for rigid links.
    """
    w = 0.0
    for link in model.params.links:
        if link.n_elements:
            w = max(w, 45.0 * (link.EI / link.mass_per_length) ** 0.5 * (link.n_elements / link.length) ** 2)
    return w


def compile_pays(model: ManipulatorModel, duration: float) -> bool:
    """Whether compiling beats CasADi's VM for a CVODES run of ``duration`` simulated seconds.

    True when ``duration * omega_max > COMPILE_BREAK_EVEN`` (see :data:`COMPILE_BREAK_EVEN`).
    """
    return float(duration) * highest_frequency_estimate(model) > COMPILE_BREAK_EVEN


def compile_for_run(model: ManipulatorModel, duration: float) -> None:
    """Compile an uncompiled ``compile="auto"`` model if this run pays for it (:func:`compile_pays`).

    Called by :func:`flexmanip.simulate` before a CVODES run; small models are
    compiled on first use anyway, big ones so far only when cached.
    """
    if model.compiled is not None or not getattr(model, "_compile_enabled", False):
        return
    if not getattr(model, "_compile_auto", True) or "codegen.compile_for_run_tried" in model.cache:
        return
    if find_compiler() is None or not compile_pays(model, duration):
        return
    model.cache.set("codegen.compile_for_run_tried", True)    # one attempt per model (a failure warns once)
    model.cache.set("codegen.compiled", try_compile(model, auto=False))


#: the keyword arguments of :func:`compile_model` that :func:`try_compile` passes on
_COMPILE_KEYWORDS = ("directory", "flags", "force")


def try_compile(model: ManipulatorModel, auto: bool = False, **kwargs) -> CompiledModel | None:
    """:func:`compile_model`, or None with a :class:`CompilationWarning` if that fails.

    With ``auto=True`` a model whose right-hand side has more than
    :data:`AUTO_MAX_INSTRUCTIONS` instructions is only loaded if it is
    already cached (compiling it would take longer than it saves for a
    typical short simulation); otherwise None is returned without a warning.

    Parameters
    ----------
    model : FlexibleManipulator
        The model to compile.
    auto : bool
        Apply the size rule above (the ``compile="auto"`` behaviour).
    **kwargs
        Passed to :func:`compile_model`: ``directory``, ``flags``, ``force``.
        Any other keyword is a mistake, refused with a :class:`TypeError`
        (not turned into a warning and a None like a failed compilation).

    Returns
    -------
    CompiledModel or None
    """
    unknown = sorted(set(kwargs) - set(_COMPILE_KEYWORDS))
    if unknown:
        raise TypeError(f"try_compile() got unexpected keyword argument(s) {', '.join(map(repr, unknown))}; "
                        f"allowed: {', '.join(_COMPILE_KEYWORDS)} (those of compile_model)")
    try:
        if auto and model.ode.n_instructions() > AUTO_MAX_INSTRUCTIONS:
            compiler = find_compiler()
            flags = tuple(kwargs.get("flags") or DEFAULT_FLAGS)
            if compiler is None:
                return None
            d = Path(kwargs["directory"]) if kwargs.get("directory") else cache_dir()
            if not (d / f"flexmanip_{model_key(model, compiler, flags)}{_SUFFIX}").is_file():
                return None
        return compile_model(model, **kwargs)
    except Exception as exc:  # noqa: BLE001 - any failure means: use the VM
        warnings.warn(f"flexmanip: compiled model functions unavailable ({exc}); using CasADi's VM "
                      f"(slower). Set FLEXMANIP_NO_COMPILE=1 or compile=False to silence.",
                      CompilationWarning, stacklevel=3)
        return None
