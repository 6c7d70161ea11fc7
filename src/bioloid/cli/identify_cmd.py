"""``bioloid identify DATA.csv``: a polynomial model (ARX, ARMAX, OE, BJ) from logged data."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from bioloid.cli.common import console, emit_json


def register(app: typer.Typer) -> None:
    """Add ``bioloid identify`` to the root app."""

    @app.command("identify")
    def identify(
        data: Annotated[Path, typer.Argument(metavar="DATA.csv", help="CSV with a header row.")],
        structure: Annotated[str, typer.Option("--structure", help="arx, armax, oe or bj.")],
        na: Annotated[int, typer.Option("--na", help="Order of A (ARX, ARMAX).")] = 0,
        nb: Annotated[int, typer.Option("--nb", help="Number of B coefficients.")] = 1,
        nc: Annotated[int, typer.Option("--nc", help="Order of C (ARMAX, BJ).")] = 0,
        nd: Annotated[int, typer.Option("--nd", help="Order of D (BJ).")] = 0,
        nf: Annotated[int, typer.Option("--nf", help="Order of F (OE, BJ).")] = 0,
        nk: Annotated[
            int, typer.Option("--nk", help="Input delay in samples (B's leading zeros).")
        ] = 1,
        input_name: Annotated[str, typer.Option("--input", help="Input column.")] = "u",
        output_name: Annotated[str, typer.Option("--output", help="Output column.")] = "y",
        ts: Annotated[
            float | None, typer.Option("--ts", help="Sample time (s); default from a 't' column.")
        ] = None,
        validate: Annotated[
            Path | None,
            typer.Option(
                "--validate", help="Fresh CSV (same columns) for fit % and residual tests."
            ),
        ] = None,
        plot: Annotated[
            Path | None,
            typer.Option(
                "--plot", help="Measured vs simulated output (Fig. 3.16): .png/.pdf/.svg."
            ),
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Estimate a polynomial model by prediction error (MATLAB convention: powers of q⁻¹,
        B with nk leading zeros) and report its coefficients, fit % (as MATLAB compare) and
        residual tests.

        Example: bioloid identify servo.csv --structure bj --nb 1 --nc 1 --nd 1 --nf 2 --nk 1 --json
        """
        from bioloid.identification import estimate, residual_test
        from bioloid.identification.data import read_io_data
        from bioloid.identification.plots import check_plot_path, plot_compare

        if plot is not None:
            check_plot_path(plot)
        est = read_io_data(data, input_name, output_name, ts)
        model = estimate(
            est.y, est.u, structure, na=na, nb=nb, nc=nc, nd=nd, nf=nf, nk=nk, ts=est.ts
        )
        check = est
        if validate is not None:
            check = read_io_data(validate, input_name, output_name, est.ts)
        fit = model.fit_percent(check.y, check.u)
        lag = min(25, check.y.size // 2 - 1)
        res = residual_test(model, check.y, check.u, max_lag=lag) if lag >= 1 else None
        out: dict[str, Any] = model.to_dict()
        out["fit_percent"] = fit
        out["fit_on"] = "validation" if validate is not None else "estimation"
        out["fit_percent_estimation"] = model.fit_percent(est.y, est.u)
        out["n_samples"] = model.n_samples
        out["std"] = list(model.std)
        if res is not None:
            out["residuals"] = {
                "white": res.white,
                "whiteness_p": res.whiteness_p,
                "independent": res.independent,
                "independence_p": res.independence_p,
                "max_lag": lag,
            }
        if plot is not None:
            plot_compare(model, check.y, check.u, plot, output_name=output_name)
            out["plot"] = str(plot)
        if json_out:
            emit_json(out)
            return
        o = model.orders
        console.print(
            f"{model.structure.upper()} nb={o.nb} nc={o.nc} nd={o.nd} nf={o.nf} na={o.na} "
            f"nk={o.nk}, Ts={model.ts:g} s, {model.n_samples} samples"
        )
        for key in ("A", "B", "C", "D", "F"):
            if key in out:
                console.print(f"  {key} = [{', '.join(f'{v:.6g}' for v in out[key])}]")
        console.print(
            f"  fit {fit:.2f} % ({out['fit_on']} data), noise variance "
            f"{model.noise_variance:.4g}, DC gain {model.dc_gain:.4g}"
        )
        if res is not None:
            console.print(
                f"  residuals: white {'yes' if res.white else 'no'} (p={res.whiteness_p:.3g}), "
                f"independent of input {'yes' if res.independent else 'no'} "
                f"(p={res.independence_p:.3g})"
            )
        if plot is not None:
            console.print(f"  plot: {plot}")
