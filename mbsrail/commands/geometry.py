"""``mbsrail geometry SCENE``: the wheel/rail contact-geometry table of a scene's profiles, its
figures and the EN 15302 equivalent conicity (issue 13).

Writes into ``--out`` (default ``logs/<scene>-geometry-<UTC time>``; locked and atomic, see
:mod:`.folder`): ``geometry.parquet`` (the table of :mod:`mbsrail.profiles.contact_table`, with the
hash of its inputs in its metadata), ``conicity.csv`` (tan gamma_e at 1..7 mm by EN 15302 Annex B
and by harmonic linearisation), the figures ``delta_r.png``, ``contact_angle.png``,
``contact_map.png``, ``profiles.png``, and ``summary.json`` last. Tables are cached under
``--cache`` (default ``$MBSRAIL_CACHE`` or ``~/.cache/mbsrail``) in ``geometry/``, keyed by that
hash. Exit codes: 0 done, 2 invalid input (the key or file named), 3 the folder could not be
written, 130 interrupted.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from rich.table import Table

from mbsrail.commands import kit
from mbsrail.commands.folder import OutputFolder
from mbsrail.profiles.conicity import AMPLITUDES_MM, ConicityError, conicity_en15302, conicity_harmonic
from mbsrail.scene.schema import load_scene

FILES = ("geometry.parquet", "conicity.csv", "delta_r.png", "contact_angle.png", "contact_map.png", "profiles.png")


def build_parser(prog: str = "mbsrail geometry") -> argparse.ArgumentParser:
    p = kit.parser(prog, "Contact-geometry table and equivalent conicity of a scene's profiles.",
                   "scenes/ref_profiles.yaml --set contact.inclination=1:20 --out logs/geometry-1-20",
                   scene="scene file (YAML); uses contact.wheel, contact.rail, contact.inclination, "
                         "contact.nominal_radius, track.gauge, vehicle.flangeback",
                   out="output folder (default logs/<scene>-geometry-<UTC time>)", quiet="no table")
    p.add_argument("--cache", type=Path, default=None,
                   help="table cache folder (default $MBSRAIL_CACHE or ~/.cache/mbsrail)")
    p.add_argument("--no-figures", action="store_true", help="write the table and the conicity only")
    return p


def conicity_table(df) -> dict:
    """tan gamma_e at AMPLITUDES_MM by both methods (None where Delta r runs out)."""
    y, dr = df["y"].to_numpy() * 1e3, df["dr"].to_numpy() * 1e3
    out: dict[str, list[float | None]] = {"y_hat_mm": list(AMPLITUDES_MM), "en15302": [], "harmonic": []}
    for a in AMPLITUDES_MM:
        for key, fn in (("en15302", conicity_en15302), ("harmonic", conicity_harmonic)):
            try:
                out[key].append(float(fn(y, dr, [a])[0]))
            except ConicityError:
                out[key].append(None)
    return out


def main(argv: list[str] | None = None, prog: str = "mbsrail geometry") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("geometry", lambda work: _main(args, work))


def _main(args, work: kit.Work) -> int:
    from mbsrail.profiles.contact_table import (  # lazy: pandas, after the input checks
        default_cache,
        geometry_table,
        setup_from_scene,
    )
    scene = load_scene(args.scene, args.overrides)
    t0 = time.perf_counter()
    setup = setup_from_scene(scene)
    folder = work.open(args.out, f"{scene.name}-geometry", FILES, args.overwrite)
    with work.stop.interruptible():  # one call into the table builder: a signal stops it at once
        df, info = geometry_table(setup, cache_dir=args.cache or default_cache())
    seconds = time.perf_counter() - t0
    con = conicity_table(df)
    folder.write("geometry.parquet", lambda tmp: df.to_parquet(tmp, index=False), "table")
    lines = ["y_hat_mm,tan_gamma_e_en15302,tan_gamma_e_harmonic"]
    for a, e, h in zip(con["y_hat_mm"], con["en15302"], con["harmonic"]):
        lines.append(f"{a:g},{'' if e is None else f'{e:.5f}'},{'' if h is None else f'{h:.5f}'}")
    folder.write_text("conicity.csv", "\n".join(lines) + "\n", "conicity")
    jumps = df.loc[df["jump"], "y"].to_numpy()
    work.summary.update({
        "scene_name": scene.name, "input_hash": info["hash"], "cached": info["cached"],
        "table_seconds": info["seconds"], "seconds": seconds, "rows": int(len(df)),
        "wheel": setup.wheel_L.name, "rail": setup.rail_L.name, "inclination": setup.inclination,
        "gauge": setup.gauge, "flangeback": setup.flangeback, "nominal_radius": setup.r0,
        "contact_jumps_mm": sorted({round(float(v) * 1e3, 4) for v in jumps}),
        "conicity": con,
        "tan_gamma_e_3mm": con["en15302"][AMPLITUDES_MM.index(3.0)],
    })
    if not args.no_figures:
        figures(folder, df, setup, con, work.stop)
    work.stop.check()
    work.finish()
    if not args.quiet:
        _print(scene, setup, df, info, con, seconds, folder.path)
    return kit.EXIT_OK


def _print(scene, setup, df, info, con, seconds, out) -> None:
    t = Table(title=f"{scene.name}: {setup.wheel_L.name} on {setup.rail_L.name} 1:{1 / setup.inclination:g}"
              if setup.inclination else f"{scene.name}: {setup.wheel_L.name} on {setup.rail_L.name}, vertical rails")
    t.add_column("ŷ \\[mm]", justify="right")
    t.add_column("tan γe EN 15302", justify="right")
    t.add_column("tan γe harmonic", justify="right")
    for a, e, h in zip(con["y_hat_mm"], con["en15302"], con["harmonic"]):
        mark = "  ← nominal" if a == 3.0 else ""
        t.add_row(f"{a:g}", "-" if e is None else f"{e:.3f}{mark}", "-" if h is None else f"{h:.3f}")
    c = kit.console()
    c.print(t)
    jumps = sorted({round(float(v) * 1e3, 3) for v in df.loc[df["jump"], "y"]})
    how = "read from the cache" if info["cached"] else f"built in {info['seconds']:.2f} s"
    c.print(f"gauge {setup.gauge * 1e3:g} mm, flange-back {setup.flangeback * 1e3:g} mm, nominal radius "
            f"{setup.r0 * 1e3:g} mm; {len(df)} rows, table {how} (hash {info['hash'][:12]}); total {seconds:.2f} s",
            soft_wrap=True)
    c.print(f"contact jumps at y = {', '.join(f'{v:g}' for v in jumps) or 'none'} mm", soft_wrap=True)
    e3 = con["en15302"][AMPLITUDES_MM.index(3.0)]
    c.print(f"tan γe(3 mm) = {e3:.3f} (EN 15302)" if e3 is not None else "tan γe(3 mm): Delta r runs out")
    c.print(f"written to {out}/", soft_wrap=True)


def figures(folder: OutputFolder, df, setup, con, stop: kit.StopFlag) -> None:
    """The four figures, each written atomically into the folder; a signal stops between them."""
    import matplotlib  # lazy: matplotlib 310 ms at import (tools/import_costs.py)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib.pyplot 1.4 s at import (tools/import_costs.py)

    y = df["y"].to_numpy() * 1e3
    jumps = df.loc[df["jump"], "y"].to_numpy() * 1e3
    title = f"{setup.wheel_L.name} on {setup.rail_L.name}" + (
        f" 1:{1 / setup.inclination:g}" if setup.inclination else "") + f", gauge {setup.gauge * 1e3:g} mm"

    def marks(ax):
        for j in jumps:
            ax.axvline(j, color="0.85", lw=0.6, zorder=0)

    # delta r
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    marks(ax)
    ax.plot(y, df["dr"] * 1e3, color="tab:blue", lw=1.2, label="Δr = r_L − r_R")
    e3 = con["en15302"][AMPLITUDES_MM.index(3.0)]
    if e3 is not None:
        ax.plot(y, 2 * e3 * y, color="tab:red", lw=0.8, ls="--", label=f"cone 2·tanγe(3 mm)·y, tanγe = {e3:.3f}")
    ax.set(xlabel="wheelset lateral displacement y [mm]", ylabel="Δr [mm]", title=f"Rolling-radius difference: {title}")
    ax.grid(alpha=0.3)
    ax.legend()
    folder.write("delta_r.png", lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    stop.check()

    # contact angles and roll
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    for ax in (a1, a2):
        marks(ax)
    a1.plot(y, df["gamma_L"], label="γ_L (left)", color="tab:blue")
    a1.plot(y, df["gamma_R"], label="γ_R (right)", color="tab:red")
    a1.set(ylabel="contact angle γ [rad]", title=f"Contact angles and roll: {title}")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.plot(y, df["phi"] * 1e3, color="tab:green", label="roll φ")
    a2.plot(y, df["dz"] * 1e3, color="tab:purple", label="axle height change dz [mm]")
    a2.set(xlabel="wheelset lateral displacement y [mm]", ylabel="φ [mrad], dz [mm]")
    a2.legend()
    a2.grid(alpha=0.3)
    folder.write("contact_angle.png", lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    stop.check()

    # contact point map
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    for ax, key, lab in ((a1, "sw", "on the wheel profile (S) [mm]"), (a2, "ur", "on the rail profile (own frame) [mm]")):
        marks(ax)
        for X, col in (("L", "tab:blue"), ("R", "tab:red")):
            ax.plot(y, df[f"{key}_{X}"] * 1e3, ".", ms=2, color=col, label=f"{X} wheel")
            two = df[f"n_{X}"] == 2
            if two.any():
                ax.plot(y[two], df.loc[two, f"{key}2_{X}"] * 1e3, "x", ms=5, color=col, label=f"{X} second point")
        ax.set(xlabel="wheelset lateral displacement y [mm]", ylabel=f"contact point {lab}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Contact-point map: {title}")
    folder.write("contact_map.png", lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    stop.check()

    # profiles with the contact points (left side; the right is its mirror for a symmetric set)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 8), constrained_layout=True)
    w = setup.wheel_L
    a1.plot(w.y_raw * 1e3, w.z_raw * 1e3, color="0.3", lw=1.0)
    sc = a1.scatter(df["sw_L"] * 1e3, np.interp(df["sw_L"], w.y, w.z) * 1e3, c=y, cmap="coolwarm", s=10, zorder=3)
    a1.invert_yaxis()
    a1.set(xlabel="wheel profile y (S) [mm], + toward the field side", ylabel="radius offset F [mm] (down)",
           title=f"Wheel {w.name}: contact points of the left wheel, coloured by y")
    a1.grid(alpha=0.3)
    fig.colorbar(sc, ax=a1, label="y [mm]")
    r = setup.rail_L
    a2.plot(r.y_raw * 1e3, r.z_raw * 1e3, color="0.3", lw=1.0, label="rail (own frame)")
    a2.scatter(df["ur_L"] * 1e3, df["zr_L"] * 1e3, c=y, cmap="coolwarm", s=10, zorder=3)
    a2.invert_yaxis()
    a2.set_aspect("equal", adjustable="datalim")
    a2.set(xlabel="rail profile y [mm], + toward the field side", ylabel="depth z [mm] (down)",
           title=f"Rail {r.name} (not inclined): contact points of the left rail")
    a2.grid(alpha=0.3)
    folder.write("profiles.png", lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    stop.check()


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
