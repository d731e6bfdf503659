"""Writes docs/validation/ffrf-damping.md: the FFRF plant's modal damping and Table 2's loop on its linear plant.

Measured on a reference model, for the FFRF plant that ``run --plant exudyn`` builds
(:func:`~activemirror.studies.setup.plants.exudyn_plant`) with the system modal damping
(``docs/design/system-damping.md``) and with the bodies' own modal damping only:

* the damping ratios of every elastic mode below 1 kHz from Exudyn's linearization at rest (mass, stiffness and
  damping Jacobians, complex eigenvalues: :func:`~activemirror.exudyn_model.plant.damped_modes`) against the FE
  modal model's ζ = 0.005 (study §3);
* the largest |z| of Table 2's loop at 4 kHz (:func:`~activemirror.control.analysis.closed_loop_eigenvalues`) on
  the FFRF linear plant (:func:`~activemirror.studies.whatif.compare_plants.ffrf_modal_plant`) and on the modal
  engine's plant (modes to 1 kHz, residualized), and the frequency of the pole that sets it. ``--no-modal`` skips
  the modal engine's loop (on the standard model its thousands of modes make it an hour's eigenvalue problem).

Usage: python benchmarks/validate_ffrf_damping.py [--preset coarse|standard] [--model-dir DIR] [--no-modal]
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np
from reference_models import reference_folder
from threadpoolctl import threadpool_limits

from activemirror.atomic import atomic_write_text
from activemirror.control.analysis import closed_loop_eigenvalues
from activemirror.exudyn_model.damping import SYSTEM_DAMPING_CUTOFF_HZ, system_damping
from activemirror.exudyn_model.plant import damped_modes, linearized_damping, linearized_system
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.design.control_limit import actuator_modal_plant
from activemirror.studies.setup.config import ControllerConfig
from activemirror.studies.setup.plants import DEFAULT_ZETA, exudyn_plant, reduced_structure
from activemirror.studies.setup.study import make_controllers
from activemirror.studies.whatif.compare_plants import ffrf_modal_plant

PAGE = Path(__file__).resolve().parents[1] / "docs" / "validation" / "ffrf-damping.md"


def damping_row(fe, model_dir, cutoff) -> dict:
    """Damping ratios below 1 kHz of the FFRF plant's Exudyn linearization (``cutoff``: its damping cut-off)."""
    plant = exudyn_plant("exudyn", fe, model_dir, control_dt_s=1 / 4000, delay_fraction=0.5, damping_cutoff_hz=cutoff)
    s = plant.stepper.simulation_settings
    m, k, g = linearized_system(plant.exu, plant.mbs, s)
    f, z = damped_modes(m, k, linearized_damping(plant.exu, plant.mbs, s), g)
    below = f < SYSTEM_DAMPING_CUTOFF_HZ
    zb = z[below]
    off = np.abs(zb / DEFAULT_ZETA - 1) > 0.10
    return {"n": int(below.sum()), "min": float(zb.min()), "max": float(zb.max()), "off": int(off.sum()),
            "worst_hz": float(f[below][np.argmax(np.abs(zb / DEFAULT_ZETA - 1))]),
            "above_min": float(z[~below].min()) if np.any(~below) else float("nan")}


def loop_row(name, plant, mirror, stiffness) -> dict:
    z = closed_loop_eigenvalues(plant, mirror.config, mirror.dt, stiffness_n_per_m=stiffness)
    i = int(np.argmax(np.abs(z)))
    logging.info("%s: max |z| = %.8f", name, abs(z[i]))
    return {"plant": name, "modes": plant.n_modes, "radius": float(abs(z[i])),
            "pole_hz": float(abs(np.angle(z[i])) / (2 * np.pi * mirror.dt)), "stable": bool(np.all(np.abs(z) < 1))}


def page(preset: str, damping: dict, loops: list[dict], command: str) -> str:
    lines = [
        "# FFRF damping and Table 2's loop on the FFRF linear plant", "",
        f"Written by `{command}` (rerun it to regenerate this page). Method: "
        "[FFRF system damping](../design/system-damping.md). Tests: `tests/exudyn_model/test_system_damping.py`, "
        "`tests/studies/test_ffrf_linear_loop.py`.", "",
        f"Model `{preset}`; target ζ = {DEFAULT_ZETA} (study §3).", "",
        "## Damping ratios of the FFRF plant", "",
        "Exudyn's linearization of the plant of `run --plant exudyn` at rest (numerical mass, stiffness and damping "
        "Jacobians, Euler-parameter constraints projected out, complex eigenvalues).", "",
        "| damping | elastic modes < 1 kHz | min ζ | max ζ | modes off by > 10 % | the worst one [Hz] | "
        "min ζ above 1 kHz |", "|---|---|---|---|---|---|---|"]
    for label, r in damping.items():
        lines.append(f"| {label} | {r['n']} | {r['min']:.6f} | {r['max']:.6f} | {r['off']} | {r['worst_hz']:.4g} | "
                     f"{r['above_min']:.6f} |")
    lines += [
        "", "## Table 2's loop at 4 kHz", "",
        "Largest |z| of the linear closed mirror loop (no noise, quantization or saturation) and the frequency of "
        "the pole that sets it. The FFRF linear plant: the linearized structure's modes below 1 kHz with the "
        "diagonal of their damping, the rest residualized (`ffrf_modal_plant`); the modal engine's: the FE modes "
        "to 1 kHz, residualized.", "",
        "| plant | modes | max \\|z\\| | its pole [Hz] | stable |", "|---|---|---|---|---|"]
    lines += [f"| {r['plant']} | {r['modes']} | {r['radius']:.8f} | {r['pole_hz']:.2f} | "
              f"{'yes' if r['stable'] else 'no'} |" for r in loops]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("coarse", "standard"), default="coarse")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="a built reference model folder (read only), or where the preset's is built or reused "
                         "(default results/validation)")
    ap.add_argument("--no-modal", action="store_true", help="skip the modal engine's loop")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    folder = reference_folder(args.model_dir, args.preset)
    fe = load_femodel(folder / "femodel.h5")
    damping = {"system modal damping": damping_row(fe, folder, SYSTEM_DAMPING_CUTOFF_HZ),
               "bodies' modal damping only": damping_row(fe, folder, None)}
    mirror, _ = make_controllers(ControllerConfig(), fe, 0.5)
    stiffness = None if mirror.stiffness is None else np.asarray(mirror.stiffness, float)
    structure = reduced_structure(fe, folder)
    with threadpool_limits(limits=1, user_api="blas"):
        loops = [loop_row("FFRF, system modal damping", ffrf_modal_plant(system_damping(structure, DEFAULT_ZETA)),
                          mirror, stiffness),
                 loop_row("FFRF, bodies' modal damping only", ffrf_modal_plant(structure), mirror, stiffness)]
        if not args.no_modal:
            model = modal_model(fe, cutoff_hz=1000.0, damping=DEFAULT_ZETA, residualize=True)
            loops.insert(0, loop_row("modal engine", actuator_modal_plant(model, 1000.0), mirror, stiffness))
    command = "python benchmarks/validate_ffrf_damping.py" + ("" if args.preset == "coarse" else f" --preset {args.preset}")
    command += " --no-modal" if args.no_modal else ""
    atomic_write_text(args.out, page(fe.name, damping, loops, command))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
