"""C export of the LTV MPC's step: CasADi code generation of the QP call and the projection.

The LTV MPC's step is data lookup, one matrix-vector product and one dense QP
(:mod:`ocp.mpc_qp`), so it can run on a controller without Python: CasADi
generates C for the packed QP step (with DAQP, linked against the DAQP library
shipped in the CasADi wheel, or QRQP, self-contained C) and for the state
projection; the per-sample QP data go to a binary file.  qpOASES has no code
generation in CasADi, and the real-time iteration condenses in NumPy at every
sample, so neither is exported.  :func:`export_c` also writes a small C program
that replays a recorded run's QPs and compares them with Python's solutions.
"""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from flexmanip import _validate as _v

__all__ = ["CExport", "export_c", "EXPORTABLE_SOLVERS"]

#: the QP solvers whose CasADi interface generates C
EXPORTABLE_SOLVERS = ("daqp", "qrqp")

_REPLAY_C = r"""/* Replays recorded MPC QPs through the generated step and compares with Python's solutions. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "mpc_step.h"
#include "mpc_dims.h"

static double *read_all(const char *path, long *n) {
  FILE *f = fopen(path, "rb");
  if (!f) { fprintf(stderr, "cannot open %s\n", path); exit(2); }
  fseek(f, 0, SEEK_END); *n = ftell(f) / (long)sizeof(double); fseek(f, 0, SEEK_SET);
  double *buf = malloc((size_t)(*n) * sizeof(double));
  if (fread(buf, sizeof(double), (size_t)(*n), f) != (size_t)(*n)) { fprintf(stderr, "short read\n"); exit(2); }
  fclose(f);
  return buf;
}

int main(int argc, char **argv) {
  const char *dir = argc > 1 ? argv[1] : ".";
  char path[4096];
  long n_data, n_rec;
  snprintf(path, sizeof path, "%s/mpc_data.bin", dir);
  double *data = read_all(path, &n_data);
  snprintf(path, sizeof path, "%s/replay.bin", dir);
  double *rec = read_all(path, &n_rec);
  const long row = 1 + MPC_N_S + MPC_N_VAR, n_steps = n_rec / row;
  double *vec = calloc(MPC_N_IN, sizeof(double)), *out = calloc(MPC_N_OUT, sizeof(double));
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  mpc_qp_step_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const double **arg = malloc(sz_arg * sizeof(double *));
  double **res = malloc(sz_res * sizeof(double *));
  casadi_int *iw = malloc(sz_iw * sizeof(casadi_int));
  double *w = malloc(sz_w * sizeof(double));
  double worst = 0.0;
  for (long j = 0; j < n_steps; j++) {
    const double *r = rec + j * row;
    long k = (long)r[0];
    if (k >= MPC_N_DATA) k = MPC_N_DATA - 1;
    for (long i = 0; i < MPC_N_PACK; i++) vec[i] = data[k * MPC_N_PACK + i];
    for (long i = 0; i < MPC_N_S; i++) vec[MPC_N_PACK + i] = r[1 + i];
    for (long i = MPC_N_PACK + MPC_N_S; i < MPC_N_IN; i++) vec[i] = 0.0;      /* no warm start */
    arg[0] = vec; res[0] = out;
    if (mpc_qp_step(arg, res, iw, w, 0)) { fprintf(stderr, "step %ld failed\n", j); return 1; }
    for (long i = 0; i < MPC_N_VAR; i++) {
      double d = fabs(out[i] - r[1 + MPC_N_S + i]);
      if (d > worst) worst = d;
    }
  }
  printf("replayed %ld QPs, max |U_C - U_Python| = %.3e\n", n_steps, worst);
  return worst <= 1e-9 ? 0 : 1;
}
"""


@dataclass
class CExport:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    directory : pathlib.Path
        Where the files are.
    sources : list of pathlib.Path
        ``mpc_step.c`` (the QP step and the projection) and ``replay.c`` (the test).
    build_command : list of str
        The ``gcc`` command that builds ``replay`` from the sources.
    replay_steps : int
        Recorded QPs in ``replay.bin`` (0 without a run).
    """

    directory: pathlib.Path
    sources: list
    build_command: list
    replay_steps: int = 0

    def build_and_replay(self) -> tuple[bool, str]:
        """Compile the C test with ``gcc`` and run it on the recorded QPs.

        Returns
        -------
        (ok, output)
            ``ok`` when every replayed QP matches Python's to 1e-9.

        Raises
        ------
        RuntimeError
            If no C compiler is found, or the build fails.
        """
        if shutil.which("gcc") is None:
            raise RuntimeError("export_c: no gcc on the PATH to build the C test")
        b = subprocess.run(self.build_command, cwd=self.directory, capture_output=True, text=True)
        if b.returncode != 0:
            raise RuntimeError(f"export_c: the C build failed:\n{b.stderr[-2000:]}")
        r = subprocess.run([str(self.directory / "replay"), str(self.directory)], capture_output=True, text=True)
        return r.returncode == 0, (r.stdout + r.stderr).strip()


def export_c(mpc: Any, directory: Any, run: Any = None) -> CExport:
    """Write the LTV MPC's step as C (CasADi code generation), its data and a replay test.

    Parameters
    ----------
    mpc : ocp.MPC
        An LTV MPC (``kind="ltv"``) whose ``qp_solver`` is one of :data:`EXPORTABLE_SOLVERS`.
    directory : path-like
        Created if needed.
    run : ocp.MPCRun, optional
        A recorded run: its QPs are solved again in Python (no warm start) and written to
        ``replay.bin`` with the solutions, for the C test.

    Returns
    -------
    CExport

    Raises
    ------
    ValueError
        For an RTI MPC or a solver CasADi cannot generate (naming the setting).
    """
    s = mpc.settings
    if s.kind != "ltv":
        raise ValueError("kind: only the LTV MPC is exported (the real-time iteration condenses in NumPy at "
                         f"every sample); got kind={s.kind!r}")
    if s.qp_solver not in EXPORTABLE_SOLVERS:
        raise ValueError(f"qp_solver: CasADi generates C for {EXPORTABLE_SOLVERS}, not {s.qp_solver!r}; "
                         "build the MPC with MPCSettings(qp_solver='daqp') to export it")
    out = pathlib.Path(_v.path_like("directory", directory))
    out.mkdir(parents=True, exist_ok=True)
    qp = mpc.qp
    cg = ca.CodeGenerator("mpc_step.c", {"with_header": True})
    cg.add(_renamed(qp.step, "mpc_qp_step"))
    cg.add(_renamed(mpc.projection, "mpc_project"))
    cg.generate(str(out) + os.sep)
    qp.data.astype("<f8").tofile(out / "mpc_data.bin")
    n_s = qp.F.shape[2]
    dims = {"MPC_N_DATA": qp.n_data, "MPC_N_PACK": qp.data.shape[1], "MPC_N_VAR": qp.n_var, "MPC_N_S": n_s,
            "MPC_N_IN": qp.step.size1_in(0), "MPC_N_OUT": qp.step.size1_out(0), "MPC_NU": qp.nu,
            "MPC_NX": qp.nx, "MPC_NX_FULL": mpc.model.nx, "MPC_DELAY": qp.delay}
    (out / "mpc_dims.h").write_text("".join(f"#define {k} {v}\n" for k, v in dims.items()))
    (out / "replay.c").write_text(_REPLAY_C)
    steps = 0
    if run is not None:
        ks = np.rint(np.asarray(run.sample_times) / mpc.h).astype(int)
        rows = []
        for k, sk in zip(ks, np.asarray(run.qp_inputs)):
            U, _, ok, msg, _ = qp.solve(k, sk)
            if U is None or not ok:
                raise RuntimeError(f"export_c: the recorded QP of sample {k} does not solve again: {msg}")
            rows.append(np.concatenate([[float(k)], sk, U]))
        np.asarray(rows, "<f8").tofile(out / "replay.bin")
        steps = len(rows)
    root = pathlib.Path(ca.__file__).parent                       # the wheel's include/ and DAQP library
    cmd = ["gcc", "-O2", "-o", "replay", "replay.c", "mpc_step.c", f"-I{root / 'include'}", "-I."]
    if s.qp_solver == "daqp":
        cmd += [str(root / "libdaqpstat.a")]
    cmd += ["-lm"]
    return CExport(out, [out / "mpc_step.c", out / "replay.c"], cmd, steps)


def _renamed(f: ca.Function, name: str) -> ca.Function:
    """``f`` under another name (the C symbol)."""
    args = [ca.MX.sym(f"i{i}", f.sparsity_in(i)) for i in range(f.n_in())]
    return ca.Function(name, args, f.call(args))
