"""Writes docs/validation/compare-plants.md: the FFRF and modal noise responses over seeds and run lengths.

``activemirror compare-plants`` (:func:`~activemirror.studies.whatif.compare_plants.compare_plants`) with the §7
noise and quantization on: the end-of-step precision of the modal engine and the Exudyn FFRF system (and the
Guyan path with ``--guyan``), per seed and per run length (command steps of 0.5 s), their means over the
seeds, and the FFRF/modal ratio of the means. The FFRF plant carries the FE model's damping on every elastic
system mode below 1 kHz (``docs/design/system-damping.md``), so its precision should neither exceed the modal
engine's by much nor grow with the run length.

The runs are long (the FFRF system is far slower than real time): the defaults (three seeds, 2 and 6 steps) take
hours on the standard model. ``--steps`` and ``--seeds`` choose shorter sets.

Usage: python benchmarks/validate_compare_plants.py [--preset coarse|standard] [--model-dir DIR]
       [--seeds 0 1 2] [--steps 2 6] [--step-s 0.5] [--guyan]
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np
from reference_models import reference_folder

from activemirror.atomic import atomic_write_text
from activemirror.fem_import.model import load_femodel
from activemirror.studies.whatif.compare_plants import ComparisonSettings, compare_plants

PAGE = Path(__file__).resolve().parents[1] / "docs" / "validation" / "compare-plants.md"
#: Agreement required between the FFRF and modal mean precisions, |FFRF / modal − 1|.
AGREEMENT = 0.15


def runs(fe, folder, plants, seeds, steps, step_s: float = 0.5) -> dict:
    """{(steps, plant): [precision per seed] [nm]}."""
    out = {}
    for n in steps:
        for seed in seeds:
            rows, _ = compare_plants(fe, folder, ComparisonSettings(steps=n, step_s=step_s, seed=seed), plants=plants)
            for r in rows:
                out.setdefault((n, r.plant), []).append(r.end_of_step_precision_nm)
                logging.info("%d steps, seed %d, %s: %.4g nm", n, seed, r.plant, r.end_of_step_precision_nm)
    return out


def page(name, plants, seeds, steps, result, command, step_s: float = 0.5) -> str:
    lines = ["# FFRF and modal noise responses over seeds and run lengths", "",
             f"Written by `{command}` (rerun it to regenerate this page). Rationale: "
             "[comparing the plants](../design/plant-comparison.md), [FFRF system damping](../design/system-damping.md).",
             "", f"Model `{name}`; compare-plants' history (1 µm steps of {step_s:g} s on all actuators, Table 2 at 4 kHz, "
             f"§7 noise and 16-bit converters on); seeds {', '.join(map(str, seeds))}.", "",
             "| steps (run length) | plant | end-of-step precision per seed [nm] | mean [nm] | mean / modal mean |",
             "|---|---|---|---|---|"]
    for n in steps:
        modal = float(np.mean(result[(n, "modal")])) if (n, "modal") in result else float("nan")
        for p in plants:
            v = result[(n, p)]
            lines.append(f"| {n} ({step_s * n:g} s) | {p} | {', '.join(f'{x:.4g}' for x in v)} | {np.mean(v):.4g} | "
                         f"{np.mean(v) / modal:.3f} |")
    ratio = {n: np.mean(result[(n, "exudyn")]) / np.mean(result[(n, "modal")]) for n in steps
             if (n, "exudyn") in result and (n, "modal") in result}
    if ratio:
        worst = max(ratio, key=lambda n: ratio[n])
        lines += ["", f"FFRF mean over modal mean: at most {ratio[worst]:.3f} ({step_s * worst:g} s); within "
                  f"{AGREEMENT:.0%} of the modal engine at every run length: {'yes' if all(abs(r - 1) <= AGREEMENT for r in ratio.values()) else 'no'}."]
    if len(steps) > 1 and all((n, p) in result for n in steps for p in ("exudyn", "modal")):
        a, b = steps[0], steps[-1]
        growth = np.mean(result[(b, "exudyn")]) / np.mean(result[(a, "exudyn")])
        modal_growth = np.mean(result[(b, "modal")]) / np.mean(result[(a, "modal")])
        lines += ["", f"Mean precision, {step_s * b:g} s over {step_s * a:g} s: FFRF {growth:.3f}, modal "
                  f"{modal_growth:.3f} (the precision is the largest settled error over all steps of the run); "
                  f"the FFRF/modal ratio, {step_s * b:g} s over {step_s * a:g} s: {ratio[b] / ratio[a]:.3f} (a "
                  "growth of the FFRF plant's own would raise this ratio)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("coarse", "standard"), default="coarse")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="a built reference model folder (read only), or where the preset's is built or reused")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, nargs="+", default=[2, 6], help="run lengths in 0.5 s command steps")
    ap.add_argument("--step-s", type=float, default=0.5, help="command step [s] (the study's 0.5 s)")
    ap.add_argument("--guyan", action="store_true", help="also the Exudyn Guyan path")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    folder = reference_folder(args.model_dir, args.preset)
    fe = load_femodel(folder / "femodel.h5")
    plants = ("modal", "guyan", "exudyn") if args.guyan else ("modal", "exudyn")
    result = runs(fe, folder, plants, args.seeds, sorted(args.steps), args.step_s)
    command = ("python benchmarks/validate_compare_plants.py" + ("" if args.preset == "coarse" else
               f" --preset {args.preset}") + f" --seeds {' '.join(map(str, args.seeds))} --steps "
               f"{' '.join(map(str, sorted(args.steps)))}" + (" --guyan" if args.guyan else "")
               + ("" if args.step_s == 0.5 else f" --step-s {args.step_s:g}"))
    atomic_write_text(args.out, page(fe.name, plants, args.seeds, sorted(args.steps), result, command, args.step_s))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
