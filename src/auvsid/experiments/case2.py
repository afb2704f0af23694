"""Case 2 (seed §4.3): the Case 1 inputs with general (EIV) noise, recursive identification.

Protocol (stated in the report): the Case 1 design drives ``remus100-fossen`` with process
noise on the dynamics and white measurement noise on the logged commands and velocities
(levels in :func:`default_noise`). Each recursive method is initialised by a batch fit on a
small first window (the first ``INIT_FRACTION`` of the record), then updated sample by sample
over the rest of the identification window (the first 60 %). The final model runs free from
rest over the whole record on the measured commands and is scored on the last 40 % against
the noise-free outputs. Snapshots every ``snapshot_every`` samples give the eigenvalues and
the validation fit over time as the recursion runs.
"""

from __future__ import annotations

import warnings

import numpy as np
from matplotlib.figure import Figure

from auvsid.experiments.case1 import Fitted, singular_values
from auvsid.experiments.common import (
    SCORED,
    CaseResult,
    MethodResult,
    curves_caption,
    evaluate,
    plot_curves,
    plot_predictions,
    plot_singular_values,
)
from auvsid.experiments.data import open_loop_record

__all__ = ["run_case2", "recursive_methods", "default_noise"]

ID_FRACTION = 0.6
INIT_FRACTION = 0.15


def default_noise():
    """EIV noise of Case 2: 30 dB white measurement noise on commands and velocities and a
    white generalized-force process noise (std 0.2 N, 0.002 N·m roll, 0.02 N·m pitch/yaw)."""
    from auvsid.sim import NoiseSpec

    return NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02], input_snr_db=30.0,
                     output_snr_db=30.0)


def recursive_methods(harmonics: int, order: int = 6) -> list[tuple]:
    """(key, label, factory()) of the compared recursive estimators."""
    from auvsid.auv.recursive import LiftedRLS
    from auvsid.recursive import PMEIV

    def pmeiv(literal):
        def make():
            return PMEIV(order=order, horizon=3, past=3, forgetting=1.0, harmonics=harmonics,
                         feedback_harmonics=harmonics, seed_literal=literal,
                         propagator="basic_iv" if literal else "eivpm",
                         bd="output_error")
        return make

    return [
        ("literal", f"seed-literal PM-EIV (eq. 34 IV law, literal basis), {harmonics} harmonics",
         pmeiv(True)),
        ("seed_corrected", f"PM-EIV corrected, deflated feedback basis, {harmonics} "
                           "harmonics", pmeiv(False)),
        # plain RLS: the simulated-output IV variant is fragile when its instrument model is
        # fitted on the short initial window (measured: it diverged on this record)
        ("auv", "auvsid recursive AUV-aware lifted model (RLS)",
         lambda: LiftedRLS(forgetting=1.0, instruments=None)),
    ]


class _Snapshots:
    """Records eig(A) and the validation fit of a recursive estimator at given samples."""

    def __init__(self, u, y_clean, n_val):
        self.u, self.y_clean, self.n_val = u, y_clean, n_val
        self.times, self.eigs, self.fits = [], [], []

    def record(self, est, k: int):
        from auvsid.metrics import fit_percent

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                model = est.model_
                y_sim = model.simulate(self.u)
                f = fit_percent(self.y_clean[self.n_val:], y_sim[self.n_val:])
                fit = [float(f[i]) if np.isfinite(f[i]) else np.nan for i in (0, 4, 5)]
            except Exception:
                fit = [np.nan] * 3
            try:
                eig = np.asarray(est.model_.eigenvalues())
            except Exception:
                eig = np.array([])
        self.times.append(k)
        self.fits.append(fit)
        self.eigs.append(eig)


def run_case2(duration: float = 1500.0, seed: int = 0, harmonics: int = 6,
              vehicle: str = "remus100-fossen", snapshot_every: int = 300,
              progress=None) -> CaseResult:
    """Run Case 2 and return its metrics, figures and tables."""
    from auvsid._threads import single_threaded_blas

    say = progress or (lambda text: None)
    say("case 2: simulating the Case 1 design with EIV noise")
    noise = default_noise()
    rec = open_loop_record(vehicle, duration, noise=noise, seed=seed)
    n_id, n0 = rec.split_index(ID_FRACTION), rec.split_index(INIT_FRACTION)
    results: dict[str, MethodResult] = {}
    snaps: dict[str, _Snapshots] = {}
    for key, label, make in recursive_methods(harmonics):
        say(f"case 2: {label}")
        snap = _Snapshots(rec.u, rec.y_clean, n_id)

        def fit(make=make, snap=snap):
            est = make()
            est.initialize(rec.u[:n0], rec.y[:n0], dt=rec.dt)
            snap.record(est, n0)
            # blocks of snapshot_every samples: identical to a loop of single updates
            with single_threaded_blas():
                for k in range(n0, n_id, snapshot_every):
                    k1 = min(k + snapshot_every, n_id)
                    est.update_block(rec.u[k:k1], rec.y[k:k1])
                    snap.record(est, k1)
            return Fitted(est)

        results[key] = evaluate(key, label, fit, rec.u, rec.y_clean, n_id)
        snaps[key] = snap
    main = results["auv"]
    metrics = {
        "fit_percent": main.fit_percent,
        "method": main.label,
        "literal": {"fit_percent": results["literal"].fit_percent,
                    "method": results["literal"].label},
        "methods": {k: r.summary() for k, r in results.items()},
        "validation_segment": (f"t = {rec.t[n_id]:.1f}–{rec.t[-1]:.1f} s (last 40 % of the "
                               f"record, never seen by the recursion)"),
        "initial_window": f"t = 0–{rec.t[n0]:.1f} s ({n0} samples, batch fit)",
        "noise": noise.as_dict(),
    }
    figs = [
        ("case2-predictions",
         plot_predictions(rec.t, rec.y_clean, list(results.values()), n_id,
                          "Case 2: EIV noise, recursive identification (seed Figs. 7–9)"),
         "Case 2: the final recursive models in free run from rest on the measured commands, "
         "against the noise-free outputs (seed Figs. 7–9)."),
        ("case2-over-time", _plot_over_time(snaps, results, rec.dt),
         "Case 2: validation fit and eigenvalue moduli of each recursive model as the "
         "recursion runs (snapshots)."),
    ]
    sv = singular_values(results.values())
    if sv:
        figs.append(("case2-singular-values",
                     plot_singular_values(sv, "Case 2: singular values behind the order"),
                     "Normalised singular values of the PM-EIV variants (current estimate)."))
    for key in ("auv", "seed_corrected"):
        curve = plot_curves(results[key].model,
                            f"Case 2: separated static curves of {results[key].label}")
        if curve is not None:
            figs.append((f"case2-curves-{key}", curve,
                         curves_caption(results[key].model,
                                        f"the final {results[key].label}")))
    rows = [{"method": r.label, **{c: r.fit_percent.get(c) for c in SCORED},
             "status": "ok" if r.ok else r.reason, "time s": round(r.seconds, 1)}
            for r in results.values()]
    notes = [
        "Noise: " + default_noise.__doc__.split("EIV noise of Case 2: ")[1].replace("\n", " "),
        f"Initialisation: {metrics['initial_window']}; then one update per sample up to "
        f"t = {rec.t[n_id]:.1f} s. Validation: {metrics['validation_segment']}.",
    ]
    for r in results.values():
        if not r.ok:
            notes.append(f"{r.label}: {r.reason}.")
    return CaseResult("case2", "Case 2 — EIV noise, recursive identification (seed §4.3)",
                      metrics, {"eiv": results}, figs,
                      [("case2-table", rows, "Case 2: free-run fit % of the final recursive "
                        "models on the validation segment")], notes,
                      {"duration_s": duration, "seed": seed, "harmonics": harmonics,
                       "vehicle": vehicle, "identification_fraction": ID_FRACTION,
                       "initial_fraction": INIT_FRACTION, "noise": noise.as_dict()})


def _plot_over_time(snaps, results, dt) -> Figure:
    fig = Figure(figsize=(12, 4.5), layout="constrained")
    ax_f, ax_e = fig.subplots(1, 2)
    for i, (key, s) in enumerate(snaps.items()):
        if not s.times:
            continue
        tt = np.asarray(s.times) * dt
        fits = np.asarray(s.fits, dtype=float)
        # mean fit of each snapshot; a snapshot whose free run diverged (all NaN) is a gap
        ok = np.isfinite(fits)
        mean = np.where(ok.any(axis=1), np.where(ok, fits, 0.0).sum(axis=1)
                        / np.maximum(ok.sum(axis=1), 1), np.nan)
        ax_f.plot(tt, np.clip(mean, -50, 100), "o-", ms=3, color=f"C{i}",
                  label=results[key].label)
        for t_k, eig in zip(tt, s.eigs, strict=True):
            if eig.size:
                ax_e.plot(np.full(eig.size, t_k), np.abs(eig), ".", ms=3, color=f"C{i}")
    ax_f.set_xlabel("t [s]")
    ax_f.set_ylabel("mean validation fit of u, q, r [%] (clipped at −50)")
    ax_f.legend(fontsize=7)
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel("|eigenvalue| [–]")
    ax_e.axhline(1.0, color="0.5", ls=":", label="stability limit |λ| = 1")
    for i, key in enumerate(snaps):   # one legend entry per model (the points carry none)
        ax_e.plot([], [], ".", color=f"C{i}", label=results[key].label)
    ax_e.legend(fontsize=7)
    ax_e.set_title("eigenvalue moduli of A over time")
    return fig
