"""Writes docs/validation/hinge-sweep.md: the Exudyn FFRF hinge what-if against the modal engine of rebuilt FE models.

``activemirror hinge-whatif --compare-modal`` (:func:`~activemirror.studies.whatif.hinge_sweep.run_whatif`) with
noise and quantization off: per single-DOF hinge target F (k = (2πF)²J), the §11 simulation 4 history on the
baseline model's FFRF system with the hinge connectors changed, and on the modal engine of the FE model rebuilt
with the same hinge stiffness (``model build --petal-hinge-hz F``). The page gives the end-of-step error of both,
their ratio and the verdict (within 10 %), the linearized FFRF hinge modes against the nearest rebuilt FE modes,
and the metric's sensitivity to those frequencies: the modal engine rerun with the FE modes of the hinge band
(the FFRF hinge modes ±3 %) moved up by ``--shift`` (relative, shapes kept).

The FE models rebuilt per target are built or reused under ``--rebuilt-dir`` as ``model-<preset>-<F>hz`` (any
``femodel.h5`` there is taken as it is; the baseline target's folder may be the baseline model itself, the
same deck). The what-if's points are kept under ``--work`` (re-running resumes).

Usage: python benchmarks/validate_hinge_sweep.py [--preset coarse|standard] [--model-dir DIR]
       [--rebuilt-dir DIR] [--stiffness-hz 6 12 20 30] [--steps 2] [--step-s 0.5] [--work DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
from reference_models import reference_folder

from activemirror.atomic import atomic_write_text
from activemirror.fem_import.model import load_femodel
from activemirror.studies.setup.config import ModelConfig, model_folder, replace_path
from activemirror.studies.setup.study import run_study_metrics
from activemirror.studies.whatif.hinge_sweep import base_study, run_whatif, whatif_points

PAGE = Path(__file__).resolve().parents[1] / "docs" / "validation" / "hinge-sweep.md"
#: Agreement required between the FFRF what-if and the rebuilt modal engine, |FFRF / modal − 1|.
AGREEMENT = 0.10
#: Hinge band: the FE modes within this relative margin of the FFRF hinge modes.
BAND = 0.03


def nearest_fe_offset(ffrf_hz, fe_hz) -> float:
    """Largest |f_FFRF / f_FE − 1| of the FFRF hinge modes against their nearest FE modes."""
    fe_hz = np.asarray(fe_hz, float)
    return float(max(abs(f / fe_hz[np.argmin(np.abs(fe_hz - f))] - 1.0) for f in ffrf_hz))


def shifted_modes(fe, band_hz, factor: float):
    """``fe`` with the frequencies of its modes in ``band_hz`` (lo, hi) multiplied by ``factor`` (shapes kept)."""
    f = fe.modes.frequencies_hz
    ev = np.array(fe.modes.eigenvalues, float)
    sel = (f >= band_hz[0]) & (f <= band_hz[1])
    ev[sel] *= factor**2
    return dataclasses.replace(fe, modes=dataclasses.replace(fe.modes, eigenvalues=ev)), int(sel.sum())


def _latest_point(work: Path, f_hz: float) -> dict:
    """The newest finished stiffness point of ``f_hz`` under ``work`` (the points' ids also hash the source of the
    FFRF structure code, so the id is looked up by what it holds)."""
    found = [(p.stat().st_mtime, p) for p in (work / "points").glob("*.json")]
    for _, path in sorted(found, reverse=True):
        rec = json.loads(path.read_text())
        if rec.get("status") == "ok" and rec.get("stiffness_hz") == f_hz and not rec.get("damping_ratio"):
            return rec
    raise FileNotFoundError(f"no finished point of {f_hz:g} Hz under {work / 'points'}")


def sensitivity(config, rebuilt_dir: Path, work: Path, f_hz: float, hinge_hz, shifts) -> dict:
    """End-of-step error [nm] of the modal engine on the FE model rebuilt for ``f_hz`` with the modes of the hinge
    band moved by each relative ``shifts`` value: shift -> (error, modes moved)."""
    cfg = replace_path(config, "model.petal_hinge_hz", float(f_hz))
    folder = model_folder(cfg.model, rebuilt_dir)
    fe = load_femodel(folder / "femodel.h5")
    band = ((1 - BAND) * min(hinge_hz), (1 + BAND) * max(hinge_hz))
    out = {}
    for shift in shifts:
        moved, n = shifted_modes(fe, band, 1.0 + shift)
        run = replace_path(cfg, "name", f"{config.name}_modal_{f_hz:g}hz_shift{shift:g}")
        _, metrics = run_study_metrics(run, work / "shifted", plant="modal", fe=moved, progress=False,
                                       model_dir=rebuilt_dir)
        out[float(shift)] = (metrics["max_error_end_nm"], n)
    return out


def rows_of(summary: dict, fe_hinge_hz: dict, fe_offset: dict | None = None) -> list[dict]:
    """One row per stiffness point: the FFRF and modal end-of-step errors [nm], their ratio and verdict, the
    lowest FFRF hinge mode, the rebuilt FE model's lowest petal-hinge mode (``fe_hinge_hz``: F -> Hz, from
    ``model info``) and the FFRF hinge modes' largest offset to their nearest FE modes (``fe_offset``: F -> -)."""
    ffrf = {float(r["stiffness_hz"]): r for r in summary["stiffness"]}
    out = []
    for r in summary["modal_engine_overlap"]:
        f = float(r["stiffness_hz"])
        a, b = r["exudyn_nm"], r["modal_rebuilt_nm"]
        ratio = None if a is None or not b else float(a) / float(b)
        verdict = "—" if ratio is None else ("agree" if abs(ratio - 1.0) <= AGREEMENT else "differ")
        out.append({"stiffness_hz": f, "ffrf_nm": a, "modal_nm": b, "ratio": ratio, "verdict": verdict,
                    "ffrf_settle": r["exudyn_settle"], "modal_settle": r["modal_rebuilt_settle"],
                    "ffrf_hinge_hz": ffrf[f]["hinge_hz_min"], "fe_hinge_hz": fe_hinge_hz.get(f),
                    "fe_offset": (fe_offset or {}).get(f)})
    return out


def _num(v, fmt: str = ".4g") -> str:
    return "—" if v is None else format(v, fmt)


def page(name: str, summary: dict, rows: list[dict], command: str, shifted: dict | None = None) -> str:
    """The validation page (markdown)."""
    h = summary["history"]
    lines = ["# Hinge sweep: the FFRF what-if against the modal engine of rebuilt FE models", "",
             f"Written by `{command}` (rerun it to regenerate this page). Method: "
             "[hinge what-ifs](../design/hinge-whatif.md); tests: `tests/studies/test_hinge_sweep_compare.py`, "
             "`tests/studies/test_hinge_whatif.py`.", "",
             f"Model `{name}`. History: §11 simulation 4 ({h['kind']} ±{h['amplitude_m'] * 1e3:g} mm, "
             f"{h['steps']} command step(s) of {h['step_s']:g} s, Table 2 at 4 kHz, attitude loop on), sensor and "
             "actuator noise and quantization off. FFRF: the baseline model's Exudyn system with the hinge "
             "connectors set to k = (2πF)²J; modal: the modal engine of the FE model rebuilt with the same k. "
             "Metric: the end-of-step error (largest |actuator error| over the last 20 % of any step). Verdict: "
             f"agree when |FFRF / modal − 1| ≤ {AGREEMENT:g}.", "",
             "| F [Hz] | FFRF [nm] | modal [nm] | FFRF / modal | verdict | settling FFRF / modal | lowest FFRF "
             "hinge mode [Hz] | FE petal-hinge mode, `model info` [Hz] | FFRF hinge modes against the nearest FE "
             "modes, max \\|Δf/f\\| |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['stiffness_hz']:g} | {_num(r['ffrf_nm'])} | {_num(r['modal_nm'])} | "
                     f"{_num(r['ratio'], '.3f')} | {r['verdict']} | {_num(r['ffrf_settle'], '.3f')} / "
                     f"{_num(r['modal_settle'], '.3f')} | {_num(r['ffrf_hinge_hz'])} | {_num(r['fe_hinge_hz'])} | "
                     f"{_num(r.get('fe_offset'), '.2%')} |")
    if shifted:
        shifts = sorted({s for v in shifted.values() for s in v})
        lines += ["", "## The metric's sensitivity to the hinge-mode frequencies", "",
                  "The modal engine rerun on each rebuilt FE model with the frequencies of its modes in the hinge "
                  f"band (the FFRF hinge modes ±{BAND:.0%}) raised by a relative shift, shapes and everything else "
                  "kept: its end-of-step error, and the FFRF error over it.", "",
                  "| F [Hz] | modes moved | " + " | ".join(f"modal, +{s:.1%} [nm] | FFRF / it" for s in shifts) + " |",
                  "|---|---|" + "---|---|" * len(shifts)]
        ffrf = {r["stiffness_hz"]: r["ffrf_nm"] for r in rows}
        for f, v in sorted(shifted.items()):
            cells = [f"{_num(v[s][0])} | {_num(None if not v[s][0] else ffrf.get(f) / v[s][0], '.3f')}"
                     for s in shifts]
            lines.append(f"| {f:g} | {v[shifts[0]][1]} | " + " | ".join(cells) + " |")
        lines += [""] + [_explained(r, shifted.get(r["stiffness_hz"], {})) for r in rows if r["verdict"] == "differ"]
    return "\n".join(lines) + "\n"


def _explained(row: dict, shifted: dict) -> str:
    """Whether a differing point comes within the agreement once the modal engine's hinge band is moved by no more
    than the FFRF hinge modes' measured offset to the FE modes, with the part of the difference that leaves."""
    f, offset = row["stiffness_hz"], row.get("fe_offset")
    within = [(s, err) for s, (err, _) in sorted(shifted.items()) if err and offset is not None
              and s <= offset + 1e-12 and abs(row["ffrf_nm"] / err - 1.0) <= AGREEMENT]
    if within:
        s, err = within[0]
        return (f"- {f:g} Hz: FFRF / modal = {row['ratio']:.3f}. The FFRF hinge modes lie up to {offset:.2%} from the "
                f"nearest FE modes; with the FE hinge band raised by {s:.1%} the modal engine's error falls from "
                f"{row['modal_nm']:.4g} to {err:.4g} nm and FFRF / modal = {row['ffrf_nm'] / err:.3f}, within "
                f"{AGREEMENT:.0%}: that much of the difference is the FFRF reduction's hinge-mode frequencies; the "
                f"rest, {abs(row['ffrf_nm'] / err - 1.0):.1%}, is not explained here.")
    return (f"- {f:g} Hz: FFRF / modal = {row['ratio']:.3f}; moving the FE hinge band by up to the FFRF hinge modes' "
            f"offset ({_num(offset, '.2%')}) does not bring the two within {AGREEMENT:.0%}: not explained by the "
            "hinge-mode frequencies.")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("coarse", "standard"), default="coarse")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="the baseline reference model folder (read only), or where the preset's is built or reused")
    ap.add_argument("--rebuilt-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="where the FE models rebuilt per hinge target are built or reused (model-<preset>-<F>hz)")
    ap.add_argument("--stiffness-hz", type=float, nargs="+", default=[6.0, 12.0, 20.0, 30.0], metavar="F",
                    help="single-DOF hinge targets [Hz]")
    ap.add_argument("--steps", type=int, default=2, help="command steps per point")
    ap.add_argument("--step-s", type=float, default=0.5, help="command step [s] (the study's 0.5 s)")
    ap.add_argument("--shift", type=float, nargs="*", default=[0.005, 0.01], metavar="S",
                    help="relative shifts of the FE hinge-band frequencies for the sensitivity runs (none: skip them)")
    ap.add_argument("--work", type=Path, default=None, metavar="DIR",
                    help="the what-if's output folder (default results/validation/hinge-sweep-<preset>)")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    folder = reference_folder(args.model_dir, args.preset)
    work = args.work or Path("results/validation") / f"hinge-sweep-{args.preset}"
    config = base_study(args.steps, args.step_s, preset=args.preset, noise=False)
    summary = run_whatif(whatif_points(args.stiffness_hz), config, folder, work, modal_models_dir=args.rebuilt_dir)
    fe_hinge, offset, shifted = {}, {}, {}
    ffrf = {float(r["stiffness_hz"]): r for r in summary["stiffness"]}
    for f in map(float, args.stiffness_hz):
        rebuilt = model_folder(ModelConfig(preset=args.preset, petal_hinge_hz=f), args.rebuilt_dir)
        info = rebuilt / "info.json"
        fe_hinge[f] = json.loads(info.read_text()).get("petal_hinge_hz") if info.is_file() else None
        hinge_hz = (ffrf[f]["hinge_hz_min"], ffrf[f]["hinge_hz_max"])
        if (rebuilt / "femodel.h5").is_file() and None not in hinge_hz:
            point = _latest_point(work, f)
            offset[f] = nearest_fe_offset(point["hinge_modes_hz"], load_femodel(rebuilt / "femodel.h5").modes.frequencies_hz)
            if args.shift:
                shifted[f] = sensitivity(config, args.rebuilt_dir, work, f, hinge_hz, args.shift)
    command = ("python benchmarks/validate_hinge_sweep.py" + ("" if args.preset == "coarse" else
               f" --preset {args.preset}") + f" --stiffness-hz {' '.join(f'{f:g}' for f in args.stiffness_hz)}"
               f" --steps {args.steps}" + ("" if args.step_s == 0.5 else f" --step-s {args.step_s:g}")
               + ("" if args.shift == [0.005, 0.01] else f" --shift {' '.join(f'{x:g}' for x in args.shift)}"))
    name = json.loads((folder / "info.json").read_text()).get("name", args.preset)
    atomic_write_text(args.out, page(name, summary, rows_of(summary, fe_hinge, offset), command, shifted))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
