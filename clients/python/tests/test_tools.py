"""The Python module against the C++ tools on the shipped examples: `armpc simulate`, `armpc
analyze` and `armpc identify` run here, and their files (written in round-trip digits) must
agree with what the module computes to 1e-12."""
import csv

import numpy as np
import pytest

import armpc

TOL = 1e-12


def simulation_files(examples):
    """The shipped files `armpc simulate` reads (a plant and controllers: simulation files)."""
    out = []
    for f in sorted(examples.glob("*.yaml")):
        text = f.read_text()
        if "\nplant:" in text and "\ncontrollers:" in text:
            out.append(f)
    return out


def close(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    both_nan = np.isnan(a) & np.isnan(b)
    err = np.where(both_nan, 0.0, np.abs(a - b) / np.maximum(1.0, np.abs(b)))
    assert np.all(err <= TOL), f"largest relative difference {np.nanmax(err)}"


def read_trace(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {name: [row[i] for row in body] for i, name in enumerate(header)}


def test_simulate_matches_the_tool_on_every_simulation_example(examples, armpc_tool, tmp_path):
    files = simulation_files(examples)
    assert len(files) >= 4, files
    for f in files:
        out = tmp_path / (f.stem + ".csv")
        armpc_tool("simulate", f, "--csv", out, "--quiet")
        tool = read_trace(out)
        mine = armpc.simulate(armpc.load_simulation(str(f)))
        close([float(v) for v in tool["k"]], mine["k"])
        for sig in ("r", "y", "u", "du"):
            for i in range(mine[sig].shape[0]):
                close([float(v) for v in tool[f"{sig}{i + 1}"]], mine[sig][i])
        close([float(v) for v in tool["alpha"]], mine["alpha"])
        ids = [c.id for c in armpc.load_simulation(str(f)).controllers]
        for c, cid in enumerate(ids):
            assert tool[f"path_{cid}"] == [p[c] for p in mine["solver_paths"]], f


def read_dat(path):
    rows = [line.split() for line in path.read_text().splitlines() if line and not line.startswith("#")]
    return rows


@pytest.mark.parametrize("name", ["thesis-alpha.yaml", "thesis-siso-constrained.yaml"])
def test_analyze_matches_the_tool(examples, armpc_tool, tmp_path, name):
    f = examples / name
    out = tmp_path / "analysis"
    armpc_tool("analyze", f, "--out", out)
    sim = armpc.load_simulation(str(f))

    # LQG curve (10.5): lambda var_du var_y, the tool's defaults.
    close(np.array(read_dat(out / "lqg_curve.dat"), dtype=float), armpc.lqg_curve(sim))

    loops = armpc.controller_loops(sim)
    ctrl = read_dat(out / "controllers.dat")
    assert [r[0].strip('"') for r in ctrl] == [c.id for c in sim.controllers]
    for row, loop in zip(ctrl, loops):
        var_y, var_du = armpc.closed_loop_variances(loop)
        close([float(row[1]), float(row[2])], [var_du.sum(), var_y.sum()])

    # sigma_min(A_cl - e^jw I) (10.41) over the tool's 201 frequencies on [0, pi], and rho_rb
    # (its minimum, refined) below every one of them.
    rob = np.array(read_dat(out / "robustness.dat"), dtype=float)
    for c, loop in enumerate(loops):
        close(rob[:, 1 + 2 * c], [armpc.unstructured_margin(loop.a_cl, w) for w in rob[:, 0]])
        rho, w = armpc.rho_rb(loop.a_cl)
        assert rho <= rob[:, 1 + 2 * c].min() + TOL and 0.0 <= w <= np.pi

    # The alpha sweep between controllers 0 and 1.
    sweep = armpc.alpha_sweep(sim)
    rows = np.array(read_dat(out / "alpha_sweep.dat"), dtype=float)
    assert rows.shape[0] == len(sweep)
    for row, p in zip(rows, sweep):
        nan = float("nan")
        close(row[[0, 1, 2, 3, 4, 5, 6, 8]],
              [p["alpha"], p["spectral_radius"], p["rho_rb"], p["rho_gain"],
               nan if p["var_du"] is None else p["var_du"], nan if p["var_y"] is None else p["var_y"],
               nan if p["cost_j"] is None else p["cost_j"], p["rho_rb_thesis"]])

    # The certificate of the pair with its level.
    cert = armpc.certify_alpha_pair(loops[0].a_cl, loops[1].a_cl)
    level, *numbers = (out / "certificate.dat").read_text().splitlines()[1].split()
    assert level == cert.level
    close(np.array(numbers, dtype=float),
          [cert.stability.rho, cert.stability.alpha_rate_limit, cert.radius0, cert.radius1,
           cert.weighted_norm0, cert.weighted_norm1, 1.0 if cert.segment_stable else 0.0])


@pytest.mark.parametrize("mu,n", [(10, "3"), (4, "auto")])
def test_identify_matches_the_tool(examples, armpc_tool, tmp_path, mu, n):
    data = examples / "thesis-11-31-prbs.csv"
    out = tmp_path / "model.yaml"
    armpc_tool("identify", data, "--inputs", "u1", "--outputs", "y1", "--mu", mu, "--n", n, "--out", out, "--quiet")
    tool_model, meta = armpc.load_model(str(out))

    # The tool's steps: split (validation 0.3), mean detrend of the training part, AUDI for the
    # order, least squares of that order.
    y, u = armpc.read_csv(str(data), ["y1"]), armpc.read_csv(str(data), ["u1"])
    split = armpc.split_train_validation(y, u, 1.0 - 0.3)
    yd, _ = armpc.detrend(split["train_outputs"], "mean")
    ud, _ = armpc.detrend(split["train_inputs"], "mean")
    audi = armpc.audi(yd, ud, mu=mu, max_order=4 if n == "auto" else max(4, int(n)))
    order = audi.suggested_order if n == "auto" else int(n)
    fit = armpc.least_squares(yd, ud, mu=mu, n=order)
    assert (tool_model.mu, tool_model.n) == (mu, order)
    for mine, tool in ((fit.model.markov, tool_model.markov), (fit.model.ar, tool_model.ar),
                       (fit.model.input, tool_model.input)):
        assert len(mine) == len(tool)
        for a, b in zip(mine, tool):
            close(a, b)
    assert meta["sample_time"] == 1.0 and meta["input_names"] == ["u1"]


def test_errors_carry_the_tools_message(armpc_tool, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sample_time: -1\nsamples: 10\n")
    with pytest.raises(armpc.ConfigError) as e:
        armpc.load_simulation(str(bad))
    p = armpc_tool("simulate", bad, check=False)
    assert p.returncode != 0
    assert str(e.value) in p.stderr + p.stdout, (str(e.value), p.stderr)
    assert str(bad) in str(e.value)
