"""Writes docs/validation/control.md: the controller presets' stability and the mirrors' soft directions.

Two facts behind ``docs/design/control-presets.md`` and ``docs/design/identification.md``, measured on a
reference model:

* the largest ``|z|`` of the linear closed mirror loop's poles (no noise, every mode of the collocated modal
  plant; :func:`~activemirror.control.analysis.closed_loop_eigenvalues`) with the Table 2 columns and the
  trend of :func:`~activemirror.control.presets.mirror_preset` beyond them (a trend, not a stability check);
* the softest directions of every mirror's stiffness block ``K̄[g, g]`` (``K̄`` the inverse of the symmetrized
  actuator flexibility): the piston on its bearings, then the soft tilt-like directions that a rigid shift of
  the identification commands cannot absorb.

The coarse preset uses the coarse reference model (baseline hinges); ``--preset standard`` the standard one,
which takes far longer.

Usage: python benchmarks/validate_control.py [--preset coarse|standard] [--model-dir DIR] [--out PAGE]
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.atomic import atomic_write_text
from activemirror.control.analysis import closed_loop_eigenvalues
from activemirror.control.presets import mirror_preset
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.fem_import.reference import build_reference_model
from activemirror.studies.design.control_limit import actuator_modal_plant

PAGE = Path(__file__).resolve().parents[1] / "docs" / "validation" / "control.md"
#: control frequencies [Hz]: the three Table 2 columns, then the trend of mirror_preset beyond them
CONTROL_HZ = (1600.0, 2800.0, 4000.0, 6000.0, 10000.0)
GROUP_NAMES = {0: "central"}


def stability_rows(model) -> list[dict]:
    """``max |z|`` of the closed loop and the frequency of the pole that sets it, per control frequency."""
    plant = actuator_modal_plant(model)
    rows = []
    for f in CONTROL_HZ:
        preset = mirror_preset(f)
        start = time.perf_counter()
        z = closed_loop_eigenvalues(plant, preset.config, preset.dt_s)
        i = int(np.argmax(np.abs(z)))
        g = preset.config.pd2
        rows.append({"control_hz": f, "kp": g.kp_n_per_m, "kda": g.kda_n_s_per_m, "kd2a": g.kd2a_n_s2_per_m,
                     "radius": float(abs(z[i])), "pole_hz": float(abs(np.angle(z[i])) / (2 * np.pi * preset.dt_s)),
                     "stable": bool(np.all(np.abs(z) < 1.0))})
        logging.info("%g Hz: %s (%.1f s)", f, rows[-1], time.perf_counter() - start)
    return rows


def soft_rows(fe) -> list[dict]:
    """The three smallest eigenvalues of every mirror's block of ``K̄`` [N/m]."""
    flex = fe.actuator_flexibility()
    stiffness = np.linalg.inv(0.5 * (flex + flex.T))
    groups = np.asarray(fe.actuators.group)
    rows = []
    for g in np.unique(groups):
        idx = np.flatnonzero(groups == g)
        block = stiffness[np.ix_(idx, idx)]
        w, v = np.linalg.eigh(0.5 * (block + block.T))
        piston = np.abs(v[:, :3].T @ np.ones(idx.size)) / np.sqrt(idx.size)  # alignment with the piston
        rows.append({"group": int(g), "n": int(idx.size), "eig": w[:3], "piston": piston})
    return rows


def page(preset: str, n_modes: int, stability: list[dict], soft: list[dict]) -> str:
    lines = [
        "# Controller presets and the mirrors' soft directions", "",
        "Written by `python benchmarks/validate_control.py" + ("" if preset == "coarse" else f" --preset {preset}")
        + "` (rerun it to regenerate this page). Rationale: [controller presets](../design/control-presets.md), "
        "[identification commands](../design/identification.md).", "",
        f"Reference model `{preset}` (baseline hinges), {n_modes} modes.", "",
        "## Stability of the presets", "",
        "Poles of the linear closed mirror loop (`activemirror.control.analysis.closed_loop_eigenvalues`: no "
        "noise, quantization or saturation; every mode of the collocated modal plant, its residual flexibility) "
        "with `mirror_preset(f)`: the Table 2 columns at 1600, 2800 and 4000 Hz, the columns' trend (gains "
        "proportional to the control frequency) beyond them. Stable when max |z| < 1; on another model the "
        "trend's gains are not checked by anything, which is why the Fig. 40 loop checks its own.", "",
        "| control [Hz] | K_P [N/m] | K_Da [N·s/m] | K_D2a [N·s²/m] | max \\|z\\| | its pole [Hz] | stable |",
        "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['control_hz']:g} | {r['kp']:.4g} | {r['kda']:.4g} | {r['kd2a']:.4g} | {r['radius']:.6f} | "
              f"{r['pole_hz']:.1f} | {'yes' if r['stable'] else 'no'} |" for r in stability]
    lines += [
        "", "## Soft directions of the mirrors", "",
        "The three smallest eigenvalues of each mirror's block `K̄[g, g]` of the condensed stiffness (the inverse "
        "of the symmetrized actuator flexibility) and how much each eigenvector is the mirror's piston (1: the "
        "uniform motion along the actuator axes).", "",
        "| mirror | actuators | λ₁ [N/m] | λ₂ [N/m] | λ₃ [N/m] | piston part of v₁, v₂, v₃ |",
        "|---|---|---|---|---|---|"]
    lines += [f"| {GROUP_NAMES.get(r['group'], f'petal {r['group']}')} | {r['n']} | "
              + " | ".join(f"{x:.5g}" for x in r["eig"]) + " | " + ", ".join(f"{x:.2f}" for x in r["piston"]) + " |"
              for r in soft]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("coarse", "standard"), default="coarse")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="where the reference model is built or reused (default results/validation)")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    path = build_reference_model(args.preset, out_dir=args.model_dir / f"model-{args.preset}-baseline", figures=False)
    fe = load_femodel(path)
    model = modal_model(fe)
    with threadpool_limits(limits=1, user_api="blas"):
        stability = stability_rows(model)
    atomic_write_text(args.out, page(args.preset, int(model.omega.size), stability, soft_rows(fe)))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
