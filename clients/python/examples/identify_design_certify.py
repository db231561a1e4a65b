#!/usr/bin/env python3
"""Identify an ARMarkov model from a CSV, design two controllers on it, certify their alpha
blend and plot the LQG trade-off curve with both controllers' points (docs/python.md).

    identify_design_certify.py DATA.csv PLOT.png [--input u1] [--output y1] [--mu 10]

For example with the thesis data of the source tree, deploy/examples/thesis-11-31-prbs.csv.
"""
import argparse

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import armpc  # noqa: E402


def identify(path, input_name, output_name, mu):
    """The steps of `armpc identify`: split 70/30, mean detrend, AUDI for n, least squares.
    Also an ARX fit (mu = 1) of the same data: the plant of the analysis (its realization has
    none of the mu - 1 extra poles an identified ARMarkov model carries, 2.18)."""
    y, u = armpc.read_csv(path, [output_name]), armpc.read_csv(path, [input_name])
    split = armpc.split_train_validation(y, u, 0.7)
    yd, _ = armpc.detrend(split["train_outputs"], "mean")
    ud, _ = armpc.detrend(split["train_inputs"], "mean")
    audi = armpc.audi(yd, ud, mu=mu, max_order=4)
    n = audi.suggested_order
    fit = armpc.least_squares(yd, ud, mu=mu, n=n)
    arx = armpc.least_squares(yd, ud, mu=1, n=5)
    print(f"identified mu = {mu}, n = {n} (AUDI knee) from {yd.shape[1]} training samples, loss {fit.loss:.4g};"
          f" ARX plant n = 5, loss {arx.loss:.4g}")
    return fit.model, arx.model


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("plot")
    ap.add_argument("--input", default="u1")
    ap.add_argument("--output", default="y1")
    ap.add_argument("--mu", type=int, default=10)
    a = ap.parse_args()

    model, plant = identify(a.data, a.input, a.output, a.mu)
    tunings = [armpc.ControllerTuning("M1", prediction_horizon=10, control_horizon=1),
               armpc.ControllerTuning("M2", prediction_horizon=10, control_horizon=2, move_weight=np.array([0.1]))]
    designs = [armpc.ControllerDesign(model, t) for t in tunings]
    # The closed loops of both designs with the ARX plant (10.43, deadbeat observer).
    loops = [armpc.loop_matrices(plant, model, d) for d in designs]
    cert = armpc.certify_alpha_pair(loops[0].a_cl, loops[1].a_cl)
    print(f"certificate of the blend M1 -> M2: {cert.stability.summary(1.0)}")
    for t, loop in zip(tunings, loops):
        rho, w = armpc.rho_rb(loop.a_cl)
        print(f"  {t.id}: spectral radius {armpc.spectral_radius(loop.a_cl):.4f}, rho_rb {rho:.4f} at w = {w:.3f}")

    curve = armpc.lqg_tradeoff(plant, np.ones(1))
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.loglog(curve[:, 1], curve[:, 2], "o-", ms=3, label="LQG trade-off (10.5)")
    for t, loop in zip(tunings, loops):
        var_y, var_du = armpc.closed_loop_variances(loop)
        ax.loglog(var_du.sum(), var_y.sum(), "s", ms=9, label=f"{t.id} (N2 = {t.prediction_horizon}, M = {t.control_horizon})")
    ax.set_xlabel("var(du)")
    ax.set_ylabel("var(y)")
    ax.set_title(f"Identified model (mu = {model.mu}, n = {model.n}); blend: {cert.level}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(a.plot, dpi=100)
    print(f"plot: {a.plot}")


if __name__ == "__main__":
    main()
