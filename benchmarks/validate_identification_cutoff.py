"""Writes docs/validation/identification-cutoff.md: the simulated identification against the modal cut-off.

The simulated route of ``activemirror identify`` runs the closed loop on the modal engine with the elastic
modes up to ``--cutoff-hz`` (default ``SIMULATED_CUTOFF_HZ``) and residualized outputs (eq. (26)); this script
identifies K̄_I at several cut-offs with the same commands, noise level and seed and tabulates the errors
against K̄ (eq. (109)) and the settle check (``docs/design/identification-workflow.md``).

The coarse preset uses the coarse reference model with stiffened hinges (FE modes only up to the 40 Hz range,
so a cut-off inside them shows the limit); ``--preset standard`` runs the standard model (baseline hinges) at
1000, 250, 150 and 100 Hz, which takes far longer.

Usage: python benchmarks/validate_identification_cutoff.py [--preset coarse|standard] [--commands N]
       [--model-dir DIR] [--out PAGE]
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

import h5py

from activemirror.atomic import atomic_write_text
from activemirror.fem_import.reference import build_reference_model
from activemirror.studies.identify.workflow import SETTLE_RATIO_WARN, IdentifyOptions, run_identify

PAGE = Path(__file__).resolve().parents[1] / "docs" / "validation" / "identification-cutoff.md"
#: preset -> (hinge, cut-offs [Hz]); 1000 Hz keeps every mode of the coarse model
PRESETS = {"coarse": ("stiffened", (1000.0, 30.0, 20.0)), "standard": ("baseline", (1000.0, 250.0, 150.0, 100.0))}


def run(preset: str, commands: int, model_dir: Path) -> list[dict]:
    """One simulated identification per cut-off of ``preset``: the rows of the table."""
    hinge, cutoffs = PRESETS[preset]
    model = build_reference_model(preset, hinge=hinge, out_dir=model_dir / f"model-{preset}-{hinge}", figures=False)
    rows = []
    for cutoff in cutoffs:
        opts = IdentifyOptions(method="simulated", commands=commands, cutoff_hz=cutoff, progress=False)
        with tempfile.TemporaryDirectory() as tmp:
            result = run_identify(model, Path(tmp), opts)
            with h5py.File(Path(tmp) / "stiffness.h5", "r") as h5:
                attrs = dict(h5.attrs)
        e = result.errors
        rows.append({"cutoff_hz": cutoff, "modes": int(attrs["modal_modes"]),
                     "highest_hz": float(attrs["modal_highest_hz"]), "diag_max": e.max_abs_diagonal_pct,
                     "diag_rms": e.rms_diagonal_pct, "frobenius": 100 * e.frobenius_rel,
                     "settle": float(attrs["settle_residual_over_noise"])})
        logging.info("%g Hz: %s", cutoff, rows[-1])
    return rows


def page(preset: str, commands: int, rows: list[dict]) -> str:
    hinge = PRESETS[preset][0]
    lines = [
        "# Simulated identification against the modal cut-off", "",
        "Written by `python benchmarks/validate_identification_cutoff.py"
        + ("" if preset == "coarse" else f" --preset {preset}") + f" --commands {commands}` (rerun it to regenerate "
        "this page). Rationale: [the identification workflow](../design/identification-workflow.md).", "",
        f"Reference model `{preset}`, {hinge} hinges; `activemirror identify --method simulated`: {commands} random "
        "commands of ±10 µm, 0.5 s steps at 4 kHz with the second half averaged, noise level 1 with 16-bit "
        "quantization, attitude loop on, seed 2007; the same commands and noise for every cut-off. Errors of K̄_I "
        "against K̄ (eq. (109)) in percent; settle check: fit residual over the eq. (102) noise of the averages "
        f"(1 when settled; the workflow warns outside [{1 / SETTLE_RATIO_WARN:.2f}, {SETTLE_RATIO_WARN:g}]).", "",
        "| cut-off [Hz] | modes | highest mode [Hz] | K̄_I diag max [%] | K̄_I diag RMS [%] | Frobenius [%] "
        "| settle check |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['cutoff_hz']:g} | {r['modes']} | {r['highest_hz']:.4g} | {r['diag_max']:.4g} | "
              f"{r['diag_rms']:.4g} | {r['frobenius']:.4g} | {r['settle']:.3g} |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=sorted(PRESETS), default="coarse")
    ap.add_argument("--commands", type=int, default=300, help="identification commands per run (default 300)")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="where the reference model is built or reused (default results/validation)")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = run(args.preset, args.commands, args.model_dir)
    atomic_write_text(args.out, page(args.preset, args.commands, rows))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
