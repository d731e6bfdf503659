"""Writes docs/validation/identification-ringing.md: ringing of soft petal hinges in the averaging window.

On the coarse reference model with the baseline 6 Hz petal hinges, the simulated identification of
``activemirror identify`` at several step lengths and averaging windows, with large (±100 µm) and default
(±10 µm) commands: the diagonal errors of K̄_I in units of their eq. (102) Gauss–Markov standard deviation
("z", 1 when noise-limited), the settle check (fit residual over the eq. (102) noise) and the RMS drift between
the two halves of the window (``docs/design/identification-workflow.md``).

Usage: python benchmarks/validate_identification_ringing.py [--commands N] [--model-dir DIR] [--out PAGE]
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

import h5py
import numpy as np

from activemirror.atomic import atomic_write_text
from activemirror.fem_import.reference import build_reference_model
from activemirror.identification import noise_level, random_commands, steady_response
from activemirror.studies.identify.workflow import IdentifyOptions, load_setup, run_identify

PAGE = Path(__file__).resolve().parents[1] / "docs" / "validation" / "identification-ringing.md"
#: (step [s], averaged-out fraction y, command half range [m]) of each run
CASES = ((0.5, 0.5, 1e-4), (0.5, 0.6, 1e-4), (0.5, 0.8, 1e-4), (1.0, 0.5, 1e-4), (1.0, 0.6, 1e-4),
         (1.0, 0.8, 1e-4), (0.5, 0.5, 1e-5))


def normalized_diagonal_errors(k_i, k, p_bar, n_avg) -> np.ndarray:
    """(K̄_I,ii - K̄_ii) / std_i with the Gauss–Markov std of eq. (102) errors at noise level 1."""
    sp, sf = noise_level(1).std_of_mean(n_avg)
    pc = p_bar - p_bar.mean(axis=0)
    std = np.sqrt((sf**2 + (k**2).sum(axis=1) * sp**2) * np.diag(np.linalg.inv(pc.T @ pc)))
    return (np.diag(k_i) - np.diag(k)) / std


def run(commands: int, model_dir: Path) -> list[dict]:
    model = build_reference_model("coarse", hinge="baseline", out_dir=model_dir / "model-coarse-baseline",
                                  figures=False)
    setup = load_setup(model)
    k = setup.k_true_n_per_m
    rows = []
    for step_s, y, amplitude in CASES:
        opts = IdentifyOptions(method="simulated", commands=commands, step_s=step_s, settle_fraction=y, noise=1,
                               amplitude_m=amplitude, progress=False)
        with tempfile.TemporaryDirectory() as tmp:
            result = run_identify(model, Path(tmp), opts)
            with h5py.File(Path(tmp) / "stiffness.h5", "r") as h5:
                attrs = dict(h5.attrs)
        # the commands of run_identify (the first draw of its seeded generator) and their steady positions
        p_req = random_commands(np.random.default_rng(opts.seed), commands, setup.fe.actuators.count, amplitude)
        clean = steady_response(setup.plant, p_req).p_bar_m
        n_avg = int(attrs["n_averaged"])
        z = normalized_diagonal_errors(result.estimate.stiffness_n_per_m, k, clean, n_avg)
        rows.append({"step_s": step_s, "y": y, "amplitude_um": amplitude * 1e6,
                     "z": float(np.sqrt(np.mean(z**2))), "settle": float(attrs["settle_residual_over_noise"]),
                     "drift_nm": 1e9 * float(attrs["window_drift_rms_m"]),
                     "white_nm": 2e9 * noise_level(1).std_of_mean(n_avg)[0]})
        logging.info("%s", rows[-1])
    return rows


def page(commands: int, rows: list[dict]) -> str:
    lines = [
        "# Ringing of the baseline petal hinges in the averaging window", "",
        f"Written by `python benchmarks/validate_identification_ringing.py --commands {commands}` (rerun it to "
        "regenerate this page). Rationale: [the identification workflow](../design/identification-workflow.md); "
        "`tests/identification/test_ringing.py` asserts the mechanism.", "",
        f"Coarse reference model, baseline 6 Hz petal hinges; `activemirror identify --method simulated`: {commands} "
        "random commands, 4 kHz, noise level 1 with 16-bit quantization, attitude loop on, seed 2007; the last "
        "`1 - y` of each step averaged. z: RMS over the diagonals of (K̄_I,ii - K̄_ii) / std_i with the eq. (102) "
        "Gauss–Markov std (1 when noise-limited); settle check: fit residual over the eq. (102) noise of the "
        "averages; drift: RMS difference between the two halves of the window, beside that of white sensor noise "
        "alone.", "",
        "| step [s] | y | commands [µm] | z | settle check | drift [nm] | white noise [nm] |",
        "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['step_s']:g} | {r['y']:g} | ±{r['amplitude_um']:g} | {r['z']:.3g} | {r['settle']:.3g} | "
              f"{r['drift_nm']:.3g} | {r['white_nm']:.2g} |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commands", type=int, default=200, help="identification commands per run (default 200)")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="where the reference model is built or reused (default results/validation)")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    atomic_write_text(args.out, page(args.commands, run(args.commands, args.model_dir)))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
